#pragma once
/// \file
/// Scoring pose predictions against ground truth the PASCAL3D+ way: per occlusion level and overall,
/// with the share of each symmetric confusion (front/back, left/right) among the large errors.

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numbers>
#include <span>
#include <string>
#include <unordered_map>
#include <vector>

#include "dinemo/core/error.hpp"
#include "dinemo/core/rotation_metrics.hpp"
#include "dinemo/core/viewpoint.hpp"

namespace dinemo {

/// One image's pose: ground truth or prediction. Angles in radians.
struct PoseRecord {
  std::string id;
  Pascal3DViewpointd viewpoint;
  int level = 0;  ///< occlusion level L0..L3 (ground truth only)
};

/// kCorrect when the rotation error is below `threshold` (radians); otherwise the confusion whose
/// viewpoint is nearest the prediction if that error is below `threshold`, else kOther.
[[nodiscard]] inline PoseConfusion ClassifyConfusion(const Pascal3DViewpointd& truth,
                                                     const Pascal3DViewpointd& prediction,
                                                     double threshold = std::numbers::pi / 6) {
  const Eigen::Matrix3d R_pred = ViewpointRotation(prediction);
  if (GeodesicError(ViewpointRotation(truth), R_pred) < threshold) return PoseConfusion::kCorrect;
  PoseConfusion best = PoseConfusion::kOther;
  double best_error = threshold;
  for (PoseConfusion c : {PoseConfusion::kFrontBack, PoseConfusion::kLeftRight, PoseConfusion::kFrontBackLeftRight}) {
    const double e = GeodesicError(ViewpointRotation(ConfusedViewpoint(truth, c)), R_pred);
    if (e < best_error) {
      best_error = e;
      best = c;
    }
  }
  return best;
}

/// Shares of the predictions of a level in each PoseConfusion class (fractions of `count`).
struct ConfusionShares {
  std::size_t count = 0;
  double front_back = 0.0;
  double left_right = 0.0;
  double front_back_left_right = 0.0;
  double other = 0.0;  ///< large errors that are none of the confusions, failed and missing included
  /// Front/back, left/right or both: the flips a symmetric object invites.
  [[nodiscard]] double Flips() const { return front_back + left_right + front_back_left_right; }
};

struct PoseEvaluationOptions {
  PoseAccuracyOptions accuracy;
  /// A ground-truth image without a prediction counts as a failed prediction (error
  /// accuracy.failed_error); set false to throw instead.
  bool allow_missing = true;
};

struct PoseEvaluation {
  std::map<int, PoseAccuracy> per_level;   ///< level -> accuracy
  PoseAccuracy overall;
  std::vector<double> errors;              ///< radians, in ground-truth order (NaN = failed/missing)
  std::vector<int> levels;                 ///< level of each entry of `errors`
  std::vector<PoseConfusion> confusions;   ///< of each entry (failed/missing: kOther)
  std::map<int, ConfusionShares> confusion_per_level;
  ConfusionShares confusion_overall;
  std::size_t missing = 0;                 ///< ground-truth images without a prediction
};

/// Matches predictions to ground truth by id and computes the rotation error of each
/// (GeodesicError of the PASCAL3D+ rotations; distance plays no part).
[[nodiscard]] inline PoseEvaluation EvaluatePoses(std::span<const PoseRecord> ground_truth,
                                                  std::span<const PoseRecord> predictions,
                                                  const PoseEvaluationOptions& options = {}) {
  std::unordered_map<std::string, const PoseRecord*> by_id;
  for (const auto& p : predictions) {
    DINEMO_CHECK(by_id.emplace(p.id, &p).second, "EvaluatePoses: prediction id '", p.id,
                 "' appears twice");
  }
  PoseEvaluation ev;
  std::map<int, std::vector<double>> per_level;
  for (const auto& gt : ground_truth) {
    double err = std::numeric_limits<double>::quiet_NaN();
    const auto it = by_id.find(gt.id);
    if (it == by_id.end()) {
      DINEMO_CHECK(options.allow_missing, "EvaluatePoses: no prediction for image '", gt.id, "'");
      ++ev.missing;
    } else {
      err = GeodesicError(ViewpointRotation(gt.viewpoint), ViewpointRotation(it->second->viewpoint));
    }
    const PoseConfusion confusion = std::isfinite(err) ? ClassifyConfusion(gt.viewpoint, it->second->viewpoint)
                                                       : PoseConfusion::kOther;
    ev.errors.push_back(err);
    ev.levels.push_back(gt.level);
    ev.confusions.push_back(confusion);
    per_level[gt.level].push_back(err);
    for (ConfusionShares* shares : {&ev.confusion_per_level[gt.level], &ev.confusion_overall}) {
      ++shares->count;
      shares->front_back += confusion == PoseConfusion::kFrontBack;
      shares->left_right += confusion == PoseConfusion::kLeftRight;
      shares->front_back_left_right += confusion == PoseConfusion::kFrontBackLeftRight;
      shares->other += confusion == PoseConfusion::kOther;
    }
  }
  for (const auto& [level, errs] : per_level)
    ev.per_level[level] = SummarizeRotationErrors(errs, options.accuracy);
  ev.overall = SummarizeRotationErrors(ev.errors, options.accuracy);
  const auto normalise = [](ConfusionShares& s) {
    const double n = s.count ? static_cast<double>(s.count) : 1.0;
    s.front_back /= n;
    s.left_right /= n;
    s.front_back_left_right /= n;
    s.other /= n;
  };
  for (auto& [level, shares] : ev.confusion_per_level) normalise(shares);
  normalise(ev.confusion_overall);
  return ev;
}

/// Fraction of errors below each threshold (degrees): the accuracy-vs-threshold curve.
/// Failed (non-finite) errors are scored as `failed_error`, as in SummarizeRotationErrors.
[[nodiscard]] inline std::vector<double> AccuracyCurve(std::span<const double> errors,
                                                       std::span<const double> thresholds_deg,
                                                       const PoseAccuracyOptions& options = {}) {
  std::vector<double> curve;
  curve.reserve(thresholds_deg.size());
  for (double t : thresholds_deg) {
    const double thr = t * std::numbers::pi / 180.0;
    std::size_t n = 0;
    for (double e : errors) n += (std::isfinite(e) ? e : options.failed_error) < thr;
    curve.push_back(errors.empty() ? std::numeric_limits<double>::quiet_NaN()
                                   : static_cast<double>(n) / static_cast<double>(errors.size()));
  }
  return curve;
}

}  // namespace dinemo
