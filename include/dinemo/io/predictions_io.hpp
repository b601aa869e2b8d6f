#pragma once
/// \file
/// Pose predictions as JSON lines (`predictions.jsonl`), and ground truth for `dinemo evaluate`
/// from any supported annotation source.
///
/// One line per image (docs/formats.md): {"id", "azimuth_deg", "elevation_deg", "theta_deg",
/// "distance", "score", "std_deg": [σ azimuth, σ elevation, σ theta] (null when unknown),
/// "iterations", "time_ms", "status"}. Every angle names its unit: the reader takes `_deg` or `_rad` and
/// refuses a bare "azimuth" (the unit unknown) by name. Failed predictions carry null angles.
/// Readers ignore unknown keys.

#include <array>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "dinemo/eval/pose_evaluation.hpp"

namespace dinemo::io {

struct PosePrediction {
  std::string id;
  Pascal3DViewpointd viewpoint;  ///< radians in memory; degrees in the file
  double score = 0;
  /// Standard deviations of azimuth, elevation, theta in degrees (PoseEstimate::covariance); NaN
  /// when unknown.
  std::array<double, 3> std_deg{};
  int iterations = 0;
  double time_ms = 0;
  /// "ok", or why the inputs did not determine the pose (ToString(EstimateStatus)).
  std::string status = "ok";

  [[nodiscard]] PoseRecord ToPoseRecord() const { return {id, viewpoint, 0}; }
};

/// One JSON line (no newline); non-finite numbers become null.
[[nodiscard]] std::string SerializePrediction(const PosePrediction& p);
/// Parses one line; null angles become NaN (a failed prediction). Errors name `source`.
[[nodiscard]] PosePrediction ParsePrediction(std::string_view line, std::string_view source);
/// Reads a predictions.jsonl file (blank lines skipped). Two lines with one id, or a line over
/// 1 MiB, are refused naming the file and line.
[[nodiscard]] std::vector<PosePrediction> ReadPredictions(const std::filesystem::path& path);
/// Writes all predictions atomically.
void WritePredictions(const std::filesystem::path& path, std::span<const PosePrediction> predictions);

/// Ground truth for evaluation from `path`:
///  - an `annotations.jsonl` file, or a dataset folder holding one (ids and levels from the records);
///  - a folder of PASCAL3D+ `.mat` files (first object with a viewpoint; id = file stem), NeMo `.npz`
///    or NeMo `.json` annotations (id = file stem); `level` is given by the caller (0 default).
[[nodiscard]] std::vector<PoseRecord> ReadGroundTruth(const std::filesystem::path& path, int level = 0);

}  // namespace dinemo::io
