#pragma once
/// \file
/// Pose annotations: NeMo's per-image annotation (JSON or .npz) and PASCAL3D+ .mat records.
/// All angles are returned in RADIANS (the .mat files store degrees).

#include <array>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "dinemo/core/camera.hpp"
#include "dinemo/core/viewpoint.hpp"

namespace dinemo::io {

/// One annotated object (PASCAL3D+ `record.objects(k)`, or NeMo's single object per image).
struct Pascal3DObject {
  std::string cls;          ///< category ("car"); empty when the file does not say
  double azimuth = 0;       ///< radians
  double elevation = 0;     ///< radians
  double theta = 0;         ///< in-plane rotation, radians
  double distance = 0;      ///< CAD units
  double focal = 1;         ///< PASCAL3D+ focal (1)
  double viewport = 3000;   ///< PASCAL3D+ viewport (3000)
  double px = 0, py = 0;    ///< principal point, original-image pixels
  std::array<double, 4> bbox{};  ///< x1, y1, x2, y2 (original-image pixels)
  bool truncated = false, occluded = false, difficult = false;
  bool has_viewpoint = true;     ///< false for PASCAL3D+ objects without a viewpoint
  int cad_index = 0;             ///< CAD model number (1-based in PASCAL3D+), 0 when unknown

  /// What projecting with the viewpoint and its camera requires: finite angles and principal
  /// point, distance, focal and viewport > 0. Errors name `source` and the field. The NeMo .json
  /// and .npz readers call it; ReadPascal3DMat does not, because PASCAL3D+ has objects with a
  /// coarse viewpoint only (distance 0), whose rotation is still evaluated.
  void Check(std::string_view source) const;

  [[nodiscard]] Pascal3DViewpointd Viewpoint() const {
    return {azimuth, elevation, theta, distance};
  }
  /// The PASCAL3D+ pinhole camera of the original image (fx = fy = viewport·focal).
  [[nodiscard]] PinholeCamerad Camera(int width, int height) const {
    return Pascal3DCamera(focal, viewport, px, py, width, height);
  }
};

/// NeMo's per-image annotation (layout of PASCAL3D_NeMo annotations / car_annotation.json): the
/// object plus the crop bookkeeping. Unknown keys are ignored.
struct NemoAnnotation : Pascal3DObject {
  std::string name;               ///< image name, e.g. "n02958343_2202"
  int width = 0, height = 0;      ///< original image size
  std::array<double, 6> box{};      ///< NeMo "box"
  std::array<double, 6> box_ori{};  ///< y0, y1, x0, x1, H, W in the original image
  std::array<double, 6> box_obj{};  ///< y0, y1, x0, x1, H, W in the crop
  double resize_rate = 1;           ///< crop = original resized by this rate, then padded
  std::array<std::array<int, 2>, 3> padding{};        ///< np.pad widths (rows, cols, channels)
  std::vector<std::array<double, 2>> cropped_keypoints;  ///< (row, col) in the crop
  std::vector<int> keypoint_visible;                     ///< 1 visible, 2 not
};

/// car_annotation.json layout: required azimuth, elevation, theta, distance, principal; the rest
/// optional (focal 1, viewport 3000 by default).
[[nodiscard]] NemoAnnotation ReadNemoAnnotationJson(const std::filesystem::path& path);
/// The same fields from NeMo's .npz (a zip of .npy members, read with libzip).
[[nodiscard]] NemoAnnotation ReadNemoAnnotationNpz(const std::filesystem::path& path);

/// PASCAL3D+ annotation .mat (MATLAB v5, via matio): every `record.objects(k)` with class, bbox,
/// truncated/occluded/difficult and `viewpoint` (azimuth/elevation, or azimuth_coarse /
/// elevation_coarse when those are absent or empty; theta, distance, focal, px, py, viewport).
/// Degrees are converted to radians.
[[nodiscard]] std::vector<Pascal3DObject> ReadPascal3DMat(const std::filesystem::path& path);

}  // namespace dinemo::io
