#pragma once
/// \file
/// Rigid transform in 3-D (an element of SE(3)), generic over Scalar and clean with ceres::Jet.
///
/// Naming follows the frames: `T_cam_obj` maps object-frame points into the camera frame,
/// `p_cam = T_cam_obj * p_obj`; composition chains inner frames, `T_a_c = T_a_b * T_b_c`.

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace dinemo {

/// x ↦ R x + t with R a unit quaternion (Eigen order x, y, z, w in memory).
template <typename Scalar>
class Rigid3 {
 public:
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  using Mat3 = Eigen::Matrix<Scalar, 3, 3>;
  using Quat = Eigen::Quaternion<Scalar>;

  /// Identity.
  Rigid3() : rotation_(Quat::Identity()), translation_(Vec3::Zero()) {}
  /// From a rotation (normalised here, so callers may pass an approximate one) and translation.
  Rigid3(const Quat& rotation, const Vec3& translation)
      : rotation_(rotation.normalized()), translation_(translation) {}
  /// From a rotation matrix (assumed orthonormal with det +1) and translation.
  Rigid3(const Mat3& rotation, const Vec3& translation)
      : rotation_(Quat(rotation).normalized()), translation_(translation) {}

  [[nodiscard]] static Rigid3 Identity() { return Rigid3(); }

  [[nodiscard]] const Quat& rotation() const { return rotation_; }
  [[nodiscard]] const Vec3& translation() const { return translation_; }
  [[nodiscard]] Mat3 RotationMatrix() const { return rotation_.toRotationMatrix(); }
  /// 4×4 homogeneous matrix [R t; 0 1].
  [[nodiscard]] Eigen::Matrix<Scalar, 4, 4> Matrix() const {
    Eigen::Matrix<Scalar, 4, 4> m = Eigen::Matrix<Scalar, 4, 4>::Identity();
    m.template topLeftCorner<3, 3>() = RotationMatrix();
    m.template topRightCorner<3, 1>() = translation_;
    return m;
  }

  [[nodiscard]] Rigid3 Inverse() const {
    const Quat q_inv = rotation_.conjugate();
    return Rigid3(q_inv, -(q_inv * translation_), NoNormalize{});
  }

  /// Action on a point.
  template <typename Derived>
  [[nodiscard]] Vec3 operator*(const Eigen::MatrixBase<Derived>& p) const {
    return rotation_ * p + translation_;
  }

  /// Composition: (this ∘ other)(x) = this(other(x)).
  [[nodiscard]] Rigid3 operator*(const Rigid3& other) const {
    return Rigid3(rotation_ * other.rotation_, rotation_ * other.translation_ + translation_,
                  NoNormalize{});
  }

  /// The camera centre (origin of this frame's target seen from its source): -Rᵀ t.
  [[nodiscard]] Vec3 InverseTranslation() const { return -(rotation_.conjugate() * translation_); }

  template <typename Other>
  [[nodiscard]] Rigid3<Other> Cast() const {
    return Rigid3<Other>(rotation_.template cast<Other>(), translation_.template cast<Other>());
  }

 private:
  struct NoNormalize {};
  // Products of unit quaternions stay unit up to rounding; skip the renormalisation (and its
  // square root, which is costly for Jets) on internal paths.
  Rigid3(const Quat& q, const Vec3& t, NoNormalize) : rotation_(q), translation_(t) {}

  Quat rotation_;
  Vec3 translation_;
};

using Rigid3d = Rigid3<double>;
using Rigid3f = Rigid3<float>;

}  // namespace dinemo
