// Geodesic rotation error and accuracy summary.
#include <catch2/catch.hpp>

#include <numbers>
#include <random>

#include "dinemo/core.hpp"

TEST_CASE("GeodesicError equals the rotation angle, also near 0 and pi", "[core][metrics]") {
  std::mt19937 rng(1);
  std::normal_distribution<double> n(0, 1);
  for (double angle : {0.0, 1e-9, 1e-6, 0.3, 1.0, 2.5, std::numbers::pi - 1e-6, std::numbers::pi - 1e-9,
                       std::numbers::pi}) {
    const Eigen::Vector3d axis = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
    const Eigen::Matrix3d R0 = Eigen::Quaterniond::UnitRandom().toRotationMatrix();
    const Eigen::Matrix3d R1 = R0 * Eigen::AngleAxisd(angle, axis).toRotationMatrix();
    const double e = dinemo::GeodesicError(R0, R1);
    CHECK(e == Approx(angle).margin(std::max(1e-12, angle * 1e-7)));
    // The arccos form agrees where it is well conditioned.
    if (angle > 1e-3 && angle < std::numbers::pi - 1e-3) {
      const double acos_form = std::acos(std::clamp(((R0.transpose() * R1).trace() - 1) / 2, -1.0, 1.0));
      CHECK(e == Approx(acos_form).epsilon(1e-9));
    }
  }
  Eigen::Matrix3d nan = Eigen::Matrix3d::Identity();
  nan(0, 0) = std::numeric_limits<double>::quiet_NaN();
  CHECK(std::isnan(dinemo::GeodesicError(nan, Eigen::Matrix3d::Identity())));
}

TEST_CASE("SummarizeRotationErrors: Acc@pi/6, Acc@pi/18, median, failures", "[core][metrics]") {
  const double d = std::numbers::pi / 180.0;
  const std::vector<double> errors{1 * d, 5 * d, 9.99 * d, 10.01 * d, 29 * d, 31 * d, 170 * d,
                                   std::numeric_limits<double>::quiet_NaN()};
  const auto acc = dinemo::SummarizeRotationErrors(errors);
  CHECK(acc.count == 8);
  CHECK(acc.failed == 1);
  CHECK(acc.acc_pi_18 == Approx(3.0 / 8));
  CHECK(acc.acc_pi_6 == Approx(5.0 / 8));
  // Sorted: 1 5 9.99 10.01 29 31 90(failed) 170 -> median (10.01 + 29) / 2.
  CHECK(acc.median_deg == Approx((10.01 + 29) / 2));
  CHECK(std::isnan(dinemo::SummarizeRotationErrors({}).median_deg));
}
