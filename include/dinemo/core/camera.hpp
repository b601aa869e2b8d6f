#pragma once
/// \file
/// Pinhole camera in the computer-vision convention.
///
/// Camera frame: x right, y down, z forward (the camera looks along +z). Image coordinates are
/// continuous: the centre of pixel (row r, column c) is at (u, v) = (c + 0.5, r + 0.5).

#include <Eigen/Core>
#include <cmath>
#include <string_view>

#include "dinemo/core/error.hpp"
#include "dinemo/core/scalar.hpp"

namespace dinemo {

template <typename Scalar>
struct PinholeCamera {
  using Vec2 = Eigen::Matrix<Scalar, 2, 1>;
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;

  Scalar fx{1}, fy{1};  ///< focal lengths in pixels
  Scalar cx{0}, cy{0};  ///< principal point in continuous pixel coordinates
  int width = 0;        ///< image width in pixels
  int height = 0;       ///< image height in pixels

  /// u = fx x / z + cx, v = fy y / z + cy. No check on z: callers clip or test depth first.
  template <typename T>
  [[nodiscard]] Eigen::Matrix<T, 2, 1> Project(const Eigen::Matrix<T, 3, 1>& p_cam) const {
    const T inv_z = T(1) / p_cam.z();
    return {T(fx) * p_cam.x() * inv_z + T(cx), T(fy) * p_cam.y() * inv_z + T(cy)};
  }

  /// The ray through pixel coordinate (u, v), with z = 1.
  [[nodiscard]] Vec3 Unproject(const Vec2& uv) const {
    return {(uv.x() - cx) / fx, (uv.y() - cy) / fy, Scalar(1)};
  }

  /// 3×3 intrinsic matrix K.
  [[nodiscard]] Eigen::Matrix<Scalar, 3, 3> K() const {
    Eigen::Matrix<Scalar, 3, 3> k;
    k << fx, Scalar(0), cx, Scalar(0), fy, cy, Scalar(0), Scalar(0), Scalar(1);
    return k;
  }

  /// The camera of the image resized by `scale` (new size rounded to the nearest pixel).
  [[nodiscard]] PinholeCamera Scaled(Scalar scale) const {
    return {fx * scale, fy * scale, cx * scale, cy * scale,
            static_cast<int>(width * ToDouble(scale) + 0.5),
            static_cast<int>(height * ToDouble(scale) + 0.5)};
  }

  /// The camera of the window [x0, x0 + w) × [y0, y0 + h) of this image (x0, y0 may be negative
  /// or past the image: the crop is then padded).
  [[nodiscard]] PinholeCamera Cropped(Scalar x0, Scalar y0, int w, int h) const {
    return {fx, fy, cx - x0, cy - y0, w, h};
  }

  /// The camera of a feature map of stride `stride`: feature pixel j covers image pixels
  /// [s j, s j + s), so continuous coordinates divide by s and the image size is floor(size / s).
  [[nodiscard]] PinholeCamera FeatureMap(int stride) const {
    DINEMO_CHECK(stride > 0, "PinholeCamera::FeatureMap: stride must be positive, got ", stride);
    const Scalar s(stride);
    return {fx / s, fy / s, cx / s, cy / s, width / stride, height / stride};
  }

  template <typename Other>
  [[nodiscard]] PinholeCamera<Other> Cast() const {
    return {Other(fx), Other(fy), Other(cx), Other(cy), width, height};
  }

  /// Throws for a non-finite or non-positive focal length, a non-finite principal point or a
  /// non-positive size.
  void Check(std::string_view source = "camera") const {
    for (double f : {ToDouble(fx), ToDouble(fy)}) {
      DINEMO_CHECK(std::isfinite(f) && f > 0, source, ": focal length must be finite and > 0, got ",
                   f);
    }
    DINEMO_CHECK(std::isfinite(ToDouble(cx)) && std::isfinite(ToDouble(cy)), source,
                 ": principal point is not finite");
    DINEMO_CHECK(width > 0 && height > 0, source, ": image size must be positive, got ", width,
                 "x", height);
  }
};

using PinholeCamerad = PinholeCamera<double>;
using PinholeCameraf = PinholeCamera<float>;

}  // namespace dinemo
