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
