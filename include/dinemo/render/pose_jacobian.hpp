#pragma once
/// \file
/// Derivatives of an interpolated pixel value with respect to the pose, for a FIXED face at a
/// pixel (the face assignment comes from the rasteriser and is held constant).
///
/// Perspective-correct barycentrics of the pixel ray d = K⁻¹ (u, v, 1) against the camera-frame
/// triangle (P0, P1, P2): the hit point X = Σ b_i P_i = λ d gives b_i ∝ [X, P_j, P_k] = λ d·(P_j × P_k)
/// for (i, j, k) cyclic, so
///
///     n_i = d · (P_j × P_k),   b_i = n_i / (n_0 + n_1 + n_2).
///
/// This equals the rasteriser's screen-space 1/z-corrected barycentrics (up to its 1/256 px vertex
/// snapping) and is smooth in the vertices, so ceres::Jet can run through it.
///
/// Pose perturbation: left-multiplied twist ξ = (ρ, φ) ∈ R⁶ (translation first, then rotation),
/// T_cam_obj ← Exp(ξ) · T_cam_obj, so a camera-frame point moves by dP = ρ + φ × P at ξ = 0.

#include <Eigen/Core>

#include "dinemo/core/camera.hpp"
#include "dinemo/core/pose.hpp"
#include "dinemo/core/se3.hpp"

namespace dinemo {

/// b (3) of the pixel point uv (continuous pixel coordinates; pixel (r, c) centre = (c + .5, r + .5))
/// for the camera-frame triangle P0, P1, P2. Scalar-generic (double, float, ceres::Jet).
template <typename T>
[[nodiscard]] Eigen::Matrix<T, 3, 1> PerspectiveBarycentrics(const Eigen::Matrix<T, 3, 1>& P0,
                                                            const Eigen::Matrix<T, 3, 1>& P1,
                                                            const Eigen::Matrix<T, 3, 1>& P2,
                                                            const PinholeCamerad& camera,
                                                            const Eigen::Vector2d& uv) {
  const Eigen::Matrix<T, 3, 1> d(T((uv.x() - camera.cx) / camera.fx),
                                 T((uv.y() - camera.cy) / camera.fy), T(1));
  Eigen::Matrix<T, 3, 1> n(d.dot(P1.cross(P2)), d.dot(P2.cross(P0)), d.dot(P0.cross(P1)));
  const T s = n[0] + n[1] + n[2];
  return n / s;
}

/// The same for object-frame vertices p0, p1, p2 (typically double) seen at pose T_cam_obj (any
/// Scalar, e.g. a Jet pose inside a Ceres cost functor).
template <typename T, typename P>
[[nodiscard]] Eigen::Matrix<T, 3, 1> FaceBarycentricsAtPixel(
    const Rigid3<T>& T_cam_obj, const Eigen::Matrix<P, 3, 1>& p0_obj,
    const Eigen::Matrix<P, 3, 1>& p1_obj, const Eigen::Matrix<P, 3, 1>& p2_obj,
    const PinholeCamerad& camera, const Eigen::Vector2d& uv) {
  const Eigen::Matrix<T, 3, 1> P0 = T_cam_obj * p0_obj.template cast<T>();
  const Eigen::Matrix<T, 3, 1> P1 = T_cam_obj * p1_obj.template cast<T>();
  const Eigen::Matrix<T, 3, 1> P2 = T_cam_obj * p2_obj.template cast<T>();
  return PerspectiveBarycentrics<T>(P0, P1, P2, camera, uv);
}

/// Barycentrics and their analytic 3×6 Jacobian with respect to the left twist ξ = (ρ, φ).
struct BarycentricJacobian {
  Eigen::Vector3d bary;
  Eigen::Matrix<double, 3, 6> d_bary_d_xi;
};

/// Analytic: ∂n_i = (P_k × d)ᵀ dP_j + (d × P_j)ᵀ dP_k, dP_m = [I  −[P_m]×] ξ, ∂b_i = (∂n_i − b_i ∂s)/s.
[[nodiscard]] inline BarycentricJacobian BarycentricPoseJacobian(
    const Rigid3d& T_cam_obj, const Eigen::Vector3d& p0_obj, const Eigen::Vector3d& p1_obj,
    const Eigen::Vector3d& p2_obj, const PinholeCamerad& camera, const Eigen::Vector2d& uv) {
  const Eigen::Vector3d P[3] = {T_cam_obj * p0_obj, T_cam_obj * p1_obj, T_cam_obj * p2_obj};
  const Eigen::Vector3d d((uv.x() - camera.cx) / camera.fx, (uv.y() - camera.cy) / camera.fy, 1.0);
  Eigen::Matrix<double, 3, 6> dP[3];
  for (int m = 0; m < 3; ++m) {
    dP[m].leftCols<3>().setIdentity();
    dP[m].rightCols<3>() = -Hat(P[m]);
  }
  Eigen::Vector3d n;
  Eigen::Matrix<double, 3, 6> dn;
  for (int i = 0; i < 3; ++i) {
    const int j = (i + 1) % 3, k = (i + 2) % 3;
    n[i] = d.dot(P[j].cross(P[k]));
    dn.row(i) = P[k].cross(d).transpose() * dP[j] + d.cross(P[j]).transpose() * dP[k];
  }
  const double s = n.sum();
  BarycentricJacobian out;
  out.bary = n / s;
  const Eigen::Matrix<double, 1, 6> ds = dn.colwise().sum();
  out.d_bary_d_xi = (dn - out.bary * ds) / s;
  return out;
}

/// The interpolated value F = Σ_i b_i a_i of the attribute rows a_0..a_2 (3×D, row i for face
/// vertex i) and its D×6 Jacobian ∂F/∂ξ = aᵀ ∂b/∂ξ.
template <class Derived>
void InterpolatedValuePoseJacobian(const Rigid3d& T_cam_obj, const Eigen::Vector3d& p0_obj,
                                   const Eigen::Vector3d& p1_obj, const Eigen::Vector3d& p2_obj,
                                   const PinholeCamerad& camera, const Eigen::Vector2d& uv,
                                   const Eigen::MatrixBase<Derived>& face_attrs,
                                   Eigen::VectorXd& value, Eigen::Matrix<double, Eigen::Dynamic, 6>& J) {
  const BarycentricJacobian bj = BarycentricPoseJacobian(T_cam_obj, p0_obj, p1_obj, p2_obj, camera, uv);
  const Eigen::MatrixXd a = face_attrs.template cast<double>();
  value = a.transpose() * bj.bary;
  J = a.transpose() * bj.d_bary_d_xi;
}

}  // namespace dinemo
