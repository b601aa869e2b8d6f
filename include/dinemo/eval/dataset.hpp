#pragma once
/// \file
/// The dataset interchange layout (docs/formats.md, "Datasets"): records of `annotations.jsonl`
/// and SPair-71k-style pair files, as plain structs. Reading and writing the JSON lives in
/// dinemo::io (io/dataset_io.hpp); this header stays Eigen-only so evaluation and training code
/// can use the records without the file formats.
///
/// A dataset folder holds `annotations.jsonl` (one record per line) and the files the records
/// name, resolved relative to the folder: feature maps `features/NNNN.npy` (H, W, D float32) or
/// images `images/NNNN.png`, and masks `masks/NNNN.png` (8-bit, 255 = visible object). A
/// feature dataset also holds its neural mesh (`mesh.off`, `vertex_features.npy`,
/// `background_features.npy`, `neural_mesh.glb`); an image dataset may hold `pairs/*.json`.

#include <array>
#include <cmath>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "dinemo/core/camera.hpp"
#include "dinemo/core/error.hpp"
#include "dinemo/core/pose.hpp"
#include "dinemo/core/viewpoint.hpp"
#include "dinemo/eval/pose_evaluation.hpp"

namespace dinemo {

/// A named 2-D keypoint in record pixels; `visible` is false for self-occluded, occluded or
/// out-of-image points (their x, y are still the projection).
struct DatasetKeypoint {
  std::string name;
  double x = 0, y = 0;
  bool visible = false;

  friend bool operator==(const DatasetKeypoint&, const DatasetKeypoint&) = default;
};

/// One line of annotations.jsonl. Angles in radians (PASCAL3D+ convention, core/viewpoint.hpp);
/// the camera (fx, fy, cx, cy, width, height) is in the pixels of the record's feature map or
/// image, continuous coordinates (pixel centres at +0.5). The pose is optional: unlabeled
/// training images have none (`has_pose` false), and whatever needs the truth asks for it
/// through T_cam_obj() / ToPoseRecord(), which refuse a record without one.
struct DatasetRecord {
  std::string id;
  std::string features;   ///< relative path of the (H, W, D) .npy, or empty
  std::string image;      ///< relative path of the image, or empty
  std::string mask;       ///< relative path of the visible-object mask, or empty
  Pascal3DViewpointd viewpoint;           ///< meaningful only when has_pose
  bool has_pose = true;                   ///< false: no azimuth/elevation/theta/distance fields
  double fx = 0, fy = 0, cx = 0, cy = 0;
  int width = 0, height = 0;
  int level = 0;                            ///< occlusion level 0..3
  std::vector<DatasetKeypoint> keypoints;   ///< empty when the dataset has none
  double occlusion = -1;                    ///< measured occluded fraction ("occlusion"), −1 unknown
  int scene = -1;                           ///< index of the scene the record renders, −1 unknown
  /// Object box x1, y1, x2, y2 in record pixels ("bbox"; SPair's PCK reference), if known.
  std::optional<std::array<double, 4>> bbox;

  [[nodiscard]] PinholeCamerad Camera() const { return {fx, fy, cx, cy, width, height}; }
  /// Sets fx, fy, cx, cy, width and height from `camera`.
  void SetCamera(const PinholeCamerad& camera) {
    fx = camera.fx;
    fy = camera.fy;
    cx = camera.cx;
    cy = camera.cy;
    width = camera.width;
    height = camera.height;
  }
  [[nodiscard]] Rigid3d T_cam_obj() const {
    RequirePose();
    return ViewpointToPose(viewpoint);
  }
  [[nodiscard]] PoseRecord ToPoseRecord() const {
    RequirePose();
    return {id, viewpoint, level};
  }
  /// Throws dinemo::Error naming the record when it has no pose.
  void RequirePose() const {
    DINEMO_CHECK(has_pose, "record '", id, "' has no pose (fields 'azimuth' and 'elevation'); ground truth is "
                 "needed here");
  }

  /// Throws dinemo::Error naming `source` for a record without data file, a bad camera, a
  /// non-finite angle, a non-positive distance or a level outside 0..3.
  void Check(std::string_view source = "dataset record") const {
    DINEMO_CHECK(!features.empty() || !image.empty(), source,
                 ": record has neither 'features' nor 'image'");
    if (has_pose) {
      for (auto [name, v] : {std::pair{"azimuth", viewpoint.azimuth}, {"elevation", viewpoint.elevation},
                             {"theta", viewpoint.theta}}) {
        DINEMO_CHECK(std::isfinite(v), source, ": field '", name, "' is not finite");
      }
      DINEMO_CHECK(std::isfinite(viewpoint.distance) && viewpoint.distance > 0, source,
                   ": field 'distance' must be > 0, got ", viewpoint.distance);
    }
    Camera().Check(std::string(source) + " (fx, fy, cx, cy, width, height)");
    DINEMO_CHECK(level >= 0 && level <= 3, source, ": field 'level' must be 0..3, got ", level);
    for (const auto& k : keypoints) {
      DINEMO_CHECK(std::isfinite(k.x) && std::isfinite(k.y), source, ": keypoint '", k.name,
                   "' is not finite");
    }
  }

  friend bool operator==(const DatasetRecord& a, const DatasetRecord& b) {
    return a.id == b.id && a.has_pose == b.has_pose && a.features == b.features && a.image == b.image && a.mask == b.mask &&
           a.viewpoint.azimuth == b.viewpoint.azimuth && a.viewpoint.elevation == b.viewpoint.elevation &&
           a.viewpoint.theta == b.viewpoint.theta && a.viewpoint.distance == b.viewpoint.distance &&
           a.fx == b.fx && a.fy == b.fy && a.cx == b.cx && a.cy == b.cy && a.width == b.width &&
           a.height == b.height && a.level == b.level && a.keypoints == b.keypoints &&
           a.occlusion == b.occlusion && a.scene == b.scene && a.bbox == b.bbox;
  }
};

/// A dataset folder and its records (file names stay relative; Resolve() makes them paths).
struct Dataset {
  std::filesystem::path folder;
  std::vector<DatasetRecord> records;

  /// `relative` resolved against the folder (an absolute path is kept as is).
  [[nodiscard]] std::filesystem::path Resolve(const std::string& relative) const {
    const std::filesystem::path p(relative);
    return p.is_absolute() ? p : folder / p;
  }
  /// The neural-mesh files of a feature dataset (they may be absent).
  [[nodiscard]] std::filesystem::path NeuralMeshPath() const { return folder / "neural_mesh.glb"; }
  [[nodiscard]] std::filesystem::path MeshPath() const { return folder / "mesh.off"; }
  [[nodiscard]] std::filesystem::path VertexFeaturesPath() const { return folder / "vertex_features.npy"; }
  [[nodiscard]] std::filesystem::path BackgroundFeaturesPath() const {
    return folder / "background_features.npy";
  }
  /// Ground-truth pose records for eval/pose_evaluation.hpp.
  [[nodiscard]] std::vector<PoseRecord> PoseRecords() const {
    std::vector<PoseRecord> out;
    out.reserve(records.size());
    for (const auto& r : records) out.push_back(r.ToPoseRecord());
    return out;
  }
};

/// SPair-71k-style keypoint pair (one pairs/NNNN.json). Keypoints are listed only where they are
/// visible in both images; `kps_ids` indexes the dataset's keypoint names.
struct KeypointPair {
  std::string id;
  std::string category = "car";
  std::string src_image, trg_image;    ///< relative to the dataset folder
  std::string src_id, trg_id;          ///< record ids
  std::vector<int> kps_ids;
  std::vector<std::string> kps_names;
  std::vector<std::array<double, 2>> src_kps, trg_kps;  ///< (x, y) pixels
  std::array<double, 4> src_bndbox{}, trg_bndbox{};     ///< x1, y1, x2, y2 pixels
  int viewpoint_variation = 0;         ///< 0 small, 1 medium, 2 large (see ViewpointVariation)
  double azimuth_difference = 0;       ///< |Δ azimuth| wrapped to [0, π], radians

  friend bool operator==(const KeypointPair&, const KeypointPair&) = default;
};

/// SPair-71k's three-way viewpoint label from the azimuth difference: 0 below 45°, 1 below 90°,
/// 2 from 90° on (SPair bins azimuths in 45° steps; dinemo uses the continuous difference).
[[nodiscard]] inline int ViewpointVariation(double azimuth_difference) {
  constexpr double kQuarter = 0.25 * 3.14159265358979323846;
  return azimuth_difference < kQuarter ? 0 : azimuth_difference < 2 * kQuarter ? 1 : 2;
}

/// |a − b| wrapped to [0, π].
[[nodiscard]] inline double AzimuthDifference(double a, double b) {
  constexpr double kTwoPi = 2 * 3.14159265358979323846;
  double d = std::fmod(std::abs(a - b), kTwoPi);
  return d > 0.5 * kTwoPi ? kTwoPi - d : d;
}

}  // namespace dinemo
