// Per-level pose evaluation and accuracy curves.
#include <catch2/catch.hpp>

#include <numbers>

#include "dinemo/eval/pose_evaluation.hpp"

namespace {
constexpr double kDeg = std::numbers::pi / 180.0;
dinemo::PoseRecord Rec(std::string id, double az_deg, int level = 0) {
  return {std::move(id), {az_deg * kDeg, 10 * kDeg, 0.0, 5.0}, level};
}
}  // namespace

TEST_CASE("EvaluatePoses matches by id and scores per level", "[eval]") {
  // At elevation e an azimuth change da gives the rotation angle da exactly (rotation about the
  // object's vertical axis), so the expected errors are known.
  const std::vector<dinemo::PoseRecord> gt{Rec("a", 0, 0), Rec("b", 90, 0), Rec("c", 180, 1),
                                           Rec("d", 45, 1), Rec("e", 10, 2)};
  const std::vector<dinemo::PoseRecord> pred{Rec("b", 95), Rec("a", 20), Rec("c", 181), Rec("d", 225)};
  const auto ev = dinemo::EvaluatePoses(gt, pred);
  REQUIRE(ev.errors.size() == 5);
  CHECK(ev.errors[0] == Approx(20 * kDeg));
  CHECK(ev.errors[1] == Approx(5 * kDeg));
  CHECK(ev.errors[2] == Approx(1 * kDeg));
  CHECK(ev.errors[3] == Approx(180 * kDeg));
  CHECK(std::isnan(ev.errors[4]));
  CHECK(ev.missing == 1);
  CHECK(ev.per_level.at(0).acc_pi_6 == Approx(1.0));
  CHECK(ev.per_level.at(0).acc_pi_18 == Approx(0.5));
  CHECK(ev.per_level.at(1).acc_pi_18 == Approx(0.5));
  CHECK(ev.per_level.at(2).failed == 1);
  CHECK(ev.overall.acc_pi_6 == Approx(3.0 / 5));
  dinemo::PoseEvaluationOptions strict;
  strict.allow_missing = false;
  CHECK_THROWS_WITH(dinemo::EvaluatePoses(gt, pred, strict), Catch::Contains("'e'"));
  const std::vector<dinemo::PoseRecord> dup{Rec("a", 0), Rec("a", 1)};
  CHECK_THROWS_WITH(dinemo::EvaluatePoses(gt, dup), Catch::Contains("twice"));
}

TEST_CASE("AccuracyCurve is the empirical CDF of the errors", "[eval]") {
  const std::vector<double> errors{1 * kDeg, 5 * kDeg, 50 * kDeg, std::numeric_limits<double>::quiet_NaN()};
  const std::vector<double> thr{0.5, 2, 10, 60, 100};
  const auto c = dinemo::AccuracyCurve(errors, thr);
  CHECK(c == std::vector<double>{0.0, 0.25, 0.5, 0.75, 1.0});  // NaN scored as 90 degrees
}

TEST_CASE("ClassifyConfusion names the symmetric confusions of a left/right symmetric object", "[eval]") {
  using dinemo::PoseConfusion;
  const dinemo::Pascal3DViewpointd truth{40 * kDeg, 15 * kDeg, 5 * kDeg, 5.0};
  // Analytic: the camera centre of each confused viewpoint is the truth's reflected in x
  // (left/right), turned by π about z (front/back), or both.
  const Eigen::Vector3d C = dinemo::ViewpointCameraCentre(truth);
  CHECK((dinemo::ViewpointCameraCentre(dinemo::ConfusedViewpoint(truth, PoseConfusion::kLeftRight)) -
         Eigen::Vector3d(-C.x(), C.y(), C.z())).norm() < 1e-12);
  CHECK((dinemo::ViewpointCameraCentre(dinemo::ConfusedViewpoint(truth, PoseConfusion::kFrontBack)) -
         Eigen::Vector3d(-C.x(), -C.y(), C.z())).norm() < 1e-12);
  CHECK((dinemo::ViewpointCameraCentre(dinemo::ConfusedViewpoint(truth, PoseConfusion::kFrontBackLeftRight)) -
         Eigen::Vector3d(C.x(), -C.y(), C.z())).norm() < 1e-12);

  const auto shifted = [&](double az_deg, double theta_deg) {
    return dinemo::Pascal3DViewpointd{az_deg * kDeg, 15 * kDeg, theta_deg * kDeg, 5.0};
  };
  CHECK(dinemo::ClassifyConfusion(truth, shifted(50, 5)) == PoseConfusion::kCorrect);
  CHECK(dinemo::ClassifyConfusion(truth, shifted(40 + 175, 8)) == PoseConfusion::kFrontBack);
  CHECK(dinemo::ClassifyConfusion(truth, shifted(-45, -5)) == PoseConfusion::kLeftRight);
  CHECK(dinemo::ClassifyConfusion(truth, shifted(180 - 40 + 4, -5)) == PoseConfusion::kFrontBackLeftRight);
  // The confused azimuths are 40°, 220°, −40° and 140°: 90° lies 50° from the nearest.
  CHECK(dinemo::ClassifyConfusion(truth, shifted(90, 5)) == PoseConfusion::kOther);
  // Near the side view (a = 90°), left/right and both coincide; either way it is a flip.
  const dinemo::Pascal3DViewpointd side{100 * kDeg, 15 * kDeg, 0.0, 5.0};
  const auto c = dinemo::ClassifyConfusion(side, {-100 * kDeg, 15 * kDeg, 0.0, 5.0});
  CHECK(c == PoseConfusion::kLeftRight);

  // EvaluatePoses counts them per level; a missing prediction is "other".
  const std::vector<dinemo::PoseRecord> gt{{"a", truth, 0}, {"b", truth, 0}, {"c", truth, 0}, {"d", truth, 1}};
  const std::vector<dinemo::PoseRecord> pred{
      {"a", shifted(40, 5), 0}, {"b", shifted(220, 5), 0}, {"c", shifted(-40, -5), 0}};
  const auto ev = dinemo::EvaluatePoses(gt, pred);
  REQUIRE(ev.confusions.size() == 4);
  CHECK(ev.confusions[1] == PoseConfusion::kFrontBack);
  CHECK(ev.confusion_per_level.at(0).count == 3);
  CHECK(ev.confusion_per_level.at(0).front_back == Approx(1.0 / 3));
  CHECK(ev.confusion_per_level.at(0).left_right == Approx(1.0 / 3));
  CHECK(ev.confusion_per_level.at(0).Flips() == Approx(2.0 / 3));
  CHECK(ev.confusion_per_level.at(1).other == Approx(1.0));
  CHECK(ev.confusion_overall.Flips() == Approx(0.5));
}
