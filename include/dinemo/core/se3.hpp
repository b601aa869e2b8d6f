#pragma once
/// \file
/// SE(3) helpers on the left twist ξ = (ρ, φ) ∈ R⁶ (translation part ρ first, rotation φ second):
/// a pose is perturbed as T ← Exp(ξ) T, so a camera-frame point P moves by ρ + φ × P to first
/// order. Every pose gradient in dinemo (∂/∂ξ) uses this convention. Generic over Scalar, so
/// ceres::Jet flows through.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>

#include "dinemo/core/pose.hpp"

namespace dinemo {

/// [w]×: the skew-symmetric matrix with [w]× v = w × v.
template <typename T>
[[nodiscard]] Eigen::Matrix<T, 3, 3> Hat(const Eigen::Matrix<T, 3, 1>& w) {
  Eigen::Matrix<T, 3, 3> m;
  m << T(0), -w.z(), w.y(), w.z(), T(0), -w.x(), -w.y(), w.x(), T(0);
  return m;
}

/// The inverse of Hat on the skew-symmetric part of W: (W₂₁, W₀₂, W₁₀), exact when W is skew.
template <typename T>
[[nodiscard]] Eigen::Matrix<T, 3, 1> Vee(const Eigen::Matrix<T, 3, 3>& W) {
  return Eigen::Matrix<T, 3, 1>(W(2, 1), W(0, 2), W(1, 0));
}

/// Exp(ξ) = (exp([φ]×), V(φ) ρ) with Rodrigues' formula and V = I + (1 − cos θ)/θ² [φ]× +
/// (θ − sin θ)/θ³ [φ]×², θ = |φ|; the Taylor expansions near θ = 0.
template <typename T>
[[nodiscard]] Rigid3<T> ExpSE3(const Eigen::Matrix<T, 6, 1>& xi) {
  using std::cos;
  using std::sin;
  using std::sqrt;
  const Eigen::Matrix<T, 3, 1> rho = xi.template head<3>();
  const Eigen::Matrix<T, 3, 1> phi = xi.template tail<3>();
  const T theta2 = phi.squaredNorm();
  const Eigen::Matrix<T, 3, 3> K = Hat(phi);
  const Eigen::Matrix<T, 3, 3> K2 = K * K;
  T a, b, c;  // sin θ / θ, (1 − cos θ) / θ², (θ − sin θ) / θ³
  if (theta2 < T(1e-12)) {
    a = T(1) - theta2 / T(6);
    b = T(0.5) - theta2 / T(24);
    c = T(1) / T(6) - theta2 / T(120);
  } else {
    const T theta = sqrt(theta2);
    a = sin(theta) / theta;
    b = (T(1) - cos(theta)) / theta2;
    c = (theta - sin(theta)) / (theta2 * theta);
  }
  const Eigen::Matrix<T, 3, 3> I = Eigen::Matrix<T, 3, 3>::Identity();
  const Eigen::Matrix<T, 3, 3> R = I + a * K + b * K2;
  const Eigen::Matrix<T, 3, 3> V = I + b * K + c * K2;
  return Rigid3<T>(R, V * rho);
}

}  // namespace dinemo
