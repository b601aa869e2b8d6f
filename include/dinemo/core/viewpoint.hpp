#pragma once
/// \file
/// PASCAL3D+ viewpoints (as NeMo implements them) and their camera poses.
///
/// A viewpoint {azimuth a, elevation e, theta t, distance d} (radians; d in CAD units) places the
/// PASCAL3D+ camera at C = d (cos e sin a, −cos e cos a, sin e) in the CAD frame (z up), with
/// R_p = Rx(−(π/2 − e)) Rz(−a), looking along −z with y up. The projection rotates (u, v) in the
/// image plane by t and then flips v. dinemo's camera frame is x right, y down, z forward, so
///
///     R_cam_obj = Rx(π) Rz(t) Rx(e − π/2) Rz(−a),   t_cam_obj = −R_cam_obj C,
///
/// and the evaluation rotation of PASCAL3D+/NeMo is R_eval = Rz(t) Rx(e − π/2) Rz(−a) = Rx(π) R_cam_obj.
/// The PASCAL3D+ image plane is then the pinhole camera fx = fy = viewport · focal, (cx, cy) = (px, py).
///
/// Poles: at e = ±π/2 only a − t (e = π/2) or a + t (e = −π/2) is determined; PoseToViewpoint
/// returns azimuth 0 there and puts the whole in-plane angle into theta. Away from the poles the
/// round trip is exact to rounding (azimuth returned in [0, 2π), theta in (−π, π]).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <numbers>

#include "dinemo/core/camera.hpp"
#include "dinemo/core/error.hpp"
#include "dinemo/core/pose.hpp"
#include "dinemo/core/scalar.hpp"

namespace dinemo {

template <typename Scalar>
struct Pascal3DViewpoint {
  Scalar azimuth{0};    ///< radians
  Scalar elevation{0};  ///< radians, in [−π/2, π/2]
  Scalar theta{0};      ///< in-plane rotation, radians
  Scalar distance{5};   ///< camera-to-object-origin distance, CAD units

  template <typename Other>
  [[nodiscard]] Pascal3DViewpoint<Other> Cast() const {
    return {Other(azimuth), Other(elevation), Other(theta), Other(distance)};
  }
};

using Pascal3DViewpointd = Pascal3DViewpoint<double>;

namespace detail {
template <typename T>
Eigen::Matrix<T, 3, 3> Rz(const T& angle) {
  using std::cos;
  using std::sin;
  const T c = cos(angle), s = sin(angle);
  Eigen::Matrix<T, 3, 3> r;
  r << c, -s, T(0), s, c, T(0), T(0), T(0), T(1);
  return r;
}
template <typename T>
Eigen::Matrix<T, 3, 3> Rx(const T& angle) {
  using std::cos;
  using std::sin;
  const T c = cos(angle), s = sin(angle);
  Eigen::Matrix<T, 3, 3> r;
  r << T(1), T(0), T(0), T(0), c, -s, T(0), s, c;
  return r;
}
/// Wraps an angle into [lo, lo + 2π).
inline double WrapAngle(double angle, double lo) {
  constexpr double kTwoPi = 2.0 * std::numbers::pi;
  double a = std::fmod(angle - lo, kTwoPi);
  if (a < 0) a += kTwoPi;
  return a + lo;
}
}  // namespace detail

/// R_eval = Rz(t) Rx(e − π/2) Rz(−a): the rotation PASCAL3D+ evaluation compares (distance-free).
template <typename Scalar>
[[nodiscard]] Eigen::Matrix<Scalar, 3, 3> ViewpointRotation(const Pascal3DViewpoint<Scalar>& vp) {
  const Scalar half_pi(std::numbers::pi / 2);
  return detail::Rz(vp.theta) * detail::Rx(Scalar(vp.elevation - half_pi)) *
         detail::Rz(Scalar(-vp.azimuth));
}

/// How a pose estimate relates to the truth for an object symmetric about the x mid-plane of the
/// PASCAL3D+ CAD frame (x: width, z: up), such as a car or a chair: right, one of the truth's
/// confused viewpoints (ConfusedViewpoint) instead, or neither (eval's ClassifyConfusion).
enum class PoseConfusion { kCorrect, kFrontBack, kLeftRight, kFrontBackLeftRight, kOther };

/// The viewpoint an object of that symmetry is confused with: turned by π about z (front/back:
/// azimuth a + π), mirrored in the x mid-plane (left/right: −a, −θ; the image mirrored), or both
/// (π − a, −θ). Elevation and distance are kept; kCorrect and kOther return `vp`.
[[nodiscard]] inline Pascal3DViewpointd ConfusedViewpoint(const Pascal3DViewpointd& vp, PoseConfusion confusion) {
  constexpr double kPi = std::numbers::pi;
  Pascal3DViewpointd out = vp;
  switch (confusion) {
    case PoseConfusion::kFrontBack: out.azimuth = vp.azimuth + kPi; break;
    case PoseConfusion::kLeftRight: out.azimuth = -vp.azimuth; out.theta = -vp.theta; break;
    case PoseConfusion::kFrontBackLeftRight: out.azimuth = kPi - vp.azimuth; out.theta = -vp.theta; break;
    case PoseConfusion::kCorrect:
    case PoseConfusion::kOther: break;
  }
  return out;
}

/// Camera centre C of the viewpoint in the CAD frame.
template <typename Scalar>
[[nodiscard]] Eigen::Matrix<Scalar, 3, 1> ViewpointCameraCentre(const Pascal3DViewpoint<Scalar>& vp) {
  using std::cos;
  using std::sin;
  const Scalar ce = cos(vp.elevation);
  return {vp.distance * ce * sin(vp.azimuth), -vp.distance * ce * cos(vp.azimuth),
          vp.distance * sin(vp.elevation)};
}

/// Rx(π) = diag(1, −1, −1): from the PASCAL3D+ camera axes (y up, looking along −z) to dinemo's.
template <typename Scalar>
[[nodiscard]] Eigen::Matrix<Scalar, 3, 3> PascalToCvAxes() {
  return Eigen::Matrix<Scalar, 3, 1>(Scalar(1), Scalar(-1), Scalar(-1)).asDiagonal();
}

/// T_cam_obj of a viewpoint (dinemo camera axes).
template <typename Scalar>
[[nodiscard]] Rigid3<Scalar> ViewpointToPose(const Pascal3DViewpoint<Scalar>& vp) {
  const Eigen::Matrix<Scalar, 3, 3> R_cam_obj = PascalToCvAxes<Scalar>() * ViewpointRotation(vp);
  const Eigen::Matrix<Scalar, 3, 1> t_cam_obj = -(R_cam_obj * ViewpointCameraCentre(vp));
  return Rigid3<Scalar>(R_cam_obj, t_cam_obj);
}

/// The pose with `vp`'s rotation and the camera-frame translation `t_cam_obj`: the object turned
/// in place, not moved to vp's distance on the optical axis. The rotation is ViewpointToPose's,
/// to the last bit (taken from that pose's, not rebuilt from the matrix product).
[[nodiscard]] inline Rigid3d ViewpointRotationAt(const Pascal3DViewpointd& vp, const Eigen::Vector3d& t_cam_obj) {
  return Rigid3d(ViewpointToPose(vp).RotationMatrix(), t_cam_obj);
}

/// T_cam_obj moved along the ray through the object's origin to `distance` from the camera: the
/// rotation kept, the translation scaled, so the origin projects where it did. T_cam_obj's
/// translation must be nonzero, `distance` > 0.
[[nodiscard]] inline Rigid3d PoseAtDistance(const Rigid3d& T_cam_obj, double distance) {
  const double norm = T_cam_obj.translation().norm();
  DINEMO_CHECK(norm > 0 && distance > 0 && std::isfinite(distance),
               "PoseAtDistance: needs a nonzero translation and a distance > 0, got |t| = ", norm,
               " and distance ", distance);
  return Rigid3d(T_cam_obj.rotation(), T_cam_obj.translation() * (distance / norm));
}

/// Viewpoint of a rotation R_eval (= Rx(π) R_cam_obj) and distance. See the file comment for the
/// poles. Works in double: angle extraction is a measurement, not a differentiable path.
[[nodiscard]] inline Pascal3DViewpointd RotationToViewpoint(const Eigen::Matrix3d& R_eval,
                                                            double distance) {
  // R_eval = Rz(α) Rx(β) Rz(γ) with α = t, β = e − π/2 ∈ [−π, 0], γ = −a.
  // Row 2 = (sβ sγ, sβ cγ, cβ), column 2 = (sα sβ, −cα sβ, cβ), and sβ = −cos e ≤ 0.
  Pascal3DViewpointd vp;
  vp.distance = distance;
  const double cos_e = std::hypot(R_eval(2, 0), R_eval(2, 1));
  vp.elevation = std::atan2(R_eval(2, 2), cos_e);
  if (cos_e > 1e-12) {
    vp.theta = std::atan2(-R_eval(0, 2), R_eval(1, 2));
    vp.azimuth = -std::atan2(-R_eval(2, 0), -R_eval(2, 1));
  } else {
    // Pole: Rx(β) = diag(1, ±1, ±1) and the first column holds the combined in-plane angle.
    vp.azimuth = 0.0;
    vp.theta = std::atan2(R_eval(1, 0), R_eval(0, 0));
  }
  vp.azimuth = detail::WrapAngle(vp.azimuth, 0.0);
  vp.theta = -detail::WrapAngle(-vp.theta, -std::numbers::pi);  // into (−π, π]
  return vp;
}

/// Inverse of ViewpointToPose (double). The distance is |C| = |t| (Rᵀ is an isometry).
[[nodiscard]] inline Pascal3DViewpointd PoseToViewpoint(const Rigid3d& T_cam_obj) {
  const Eigen::Matrix3d R_eval = PascalToCvAxes<double>() * T_cam_obj.RotationMatrix();
  return RotationToViewpoint(R_eval, T_cam_obj.translation().norm());
}

/// The pinhole camera of a PASCAL3D+ annotation in the original image: fx = fy = viewport·focal,
/// principal point (px, py) used as continuous pixel coordinates.
[[nodiscard]] inline PinholeCamerad Pascal3DCamera(double focal, double viewport, double px,
                                                   double py, int width, int height) {
  return {viewport * focal, viewport * focal, px, py, width, height};
}

/// A NeMo-style crop: the image is rescaled by `scale` = distance / target_distance (so the object
/// looks as if at target_distance), then the window [x0, x0 + width) × [y0, y0 + height) of the
/// rescaled (and padded, where the window leaves it) image is kept.
struct CropWindow {
  double scale = 1.0;
  double x0 = 0.0;
  double y0 = 0.0;
  int width = 0;
  int height = 0;

  /// The camera of the crop given the camera of the original image.
  [[nodiscard]] PinholeCamerad Apply(const PinholeCamerad& original) const {
    return original.Scaled(scale).Cropped(x0, y0, width, height);
  }
  /// Maps an original-image point into the crop.
  [[nodiscard]] Eigen::Vector2d Map(const Eigen::Vector2d& uv) const {
    return {uv.x() * scale - x0, uv.y() * scale - y0};
  }
};

/// The NeMo crop of `height`×`width` centred on the principal point. With this window the crop
/// camera has its principal point at the crop centre and focal viewport·focal·scale.
[[nodiscard]] inline CropWindow NemoCropWindow(const PinholeCamerad& original, double distance,
                                               int height, int width,
                                               double target_distance = 5.0) {
  DINEMO_CHECK(std::isfinite(distance) && distance > 0, "NemoCropWindow: distance must be > 0, got ",
               distance);
  DINEMO_CHECK(height > 0 && width > 0, "NemoCropWindow: crop size must be positive");
  CropWindow w;
  w.scale = distance / target_distance;
  w.x0 = original.cx * w.scale - 0.5 * width;
  w.y0 = original.cy * w.scale - 0.5 * height;
  w.width = width;
  w.height = height;
  return w;
}

}  // namespace dinemo
