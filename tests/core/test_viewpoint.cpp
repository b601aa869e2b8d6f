// PASCAL3D+ viewpoint <-> T_cam_obj, against a literal transcription of NeMo's projection.
#include <catch2/catch.hpp>

#include <numbers>
#include <random>

#include "dinemo/core.hpp"

namespace {
constexpr double kPi = std::numbers::pi;

// NeMo/PASCAL3D+ projection written out step by step (docs/method.md §2), independent of dinemo's
// pose algebra: camera centre, R = Rx(-(pi/2 - e)) Rz(-a), P = diag(M f, M f, -1) [R | -R C],
// in-plane rotation by theta, v flip, principal point.
Eigen::Vector2d NemoProject(const Eigen::Vector3d& X, double a, double e, double t, double d,
                            double M, double px, double py) {
  const Eigen::Vector3d C(d * std::cos(e) * std::sin(a), -d * std::cos(e) * std::cos(a), d * std::sin(e));
  const double az = -a, el = -(kPi / 2 - e);
  Eigen::Matrix3d Rz, Rx;
  Rz << std::cos(az), -std::sin(az), 0, std::sin(az), std::cos(az), 0, 0, 0, 1;
  Rx << 1, 0, 0, 0, std::cos(el), -std::sin(el), 0, std::sin(el), std::cos(el);
  const Eigen::Matrix3d R = Rx * Rz;
  const Eigen::Vector3d Xc = R * (X - C);
  Eigen::Vector3d x = Eigen::Vector3d(M, M, -1).asDiagonal() * Xc;
  Eigen::Vector2d uv(x[0] / x[2], x[1] / x[2]);
  Eigen::Matrix2d R2;
  R2 << std::cos(t), -std::sin(t), std::sin(t), std::cos(t);
  uv = R2 * uv;
  uv.y() = -uv.y();
  return uv + Eigen::Vector2d(px, py);
}

double AngleDiff(double a, double b) { return std::abs(std::remainder(a - b, 2 * kPi)); }
}  // namespace

TEST_CASE("ViewpointToPose projects exactly like NeMo's PASCAL3D+ code", "[core][viewpoint]") {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> az(0, 2 * kPi), el(-1.4, 1.4), th(-kPi, kPi), dist(3, 12);
  const auto cam = dinemo::Pascal3DCamera(1.0, 3000.0, 256.7, 165.5, 500, 334);
  for (int trial = 0; trial < 200; ++trial) {
    const dinemo::Pascal3DViewpointd vp{az(rng), el(rng), th(rng), dist(rng)};
    const auto T_cam_obj = dinemo::ViewpointToPose(vp);
    for (int k = 0; k < 5; ++k) {
      const Eigen::Vector3d X = 0.4 * Eigen::Vector3d::Random();
      const Eigen::Vector3d Xc = T_cam_obj * X;
      REQUIRE(Xc.z() > 0);  // in front of dinemo's camera
      const Eigen::Vector2d ours = cam.Project(Xc);
      const Eigen::Vector2d nemo = NemoProject(X, vp.azimuth, vp.elevation, vp.theta, vp.distance,
                                               3000.0, 256.7, 165.5);
      CHECK((ours - nemo).norm() == Approx(0).margin(1e-9));
    }
    // The evaluation rotation is Rx(pi) R_cam_obj and the camera centre is at distance d.
    CHECK((dinemo::PascalToCvAxes<double>() * T_cam_obj.RotationMatrix() - dinemo::ViewpointRotation(vp))
              .norm() == Approx(0).margin(1e-12));
    CHECK((T_cam_obj.InverseTranslation() - dinemo::ViewpointCameraCentre(vp)).norm() ==
          Approx(0).margin(1e-12));
  }
}

TEST_CASE("viewpoint -> pose -> viewpoint round trip is exact away from the poles", "[core][viewpoint]") {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> az(0, 2 * kPi), el(-kPi / 2 + 1e-3, kPi / 2 - 1e-3),
      th(-kPi + 1e-9, kPi), dist(1, 20);
  double worst = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    const dinemo::Pascal3DViewpointd vp{az(rng), el(rng), th(rng), dist(rng)};
    const auto back = dinemo::PoseToViewpoint(dinemo::ViewpointToPose(vp));
    worst = std::max({worst, AngleDiff(back.azimuth, vp.azimuth), std::abs(back.elevation - vp.elevation),
                      AngleDiff(back.theta, vp.theta), std::abs(back.distance - vp.distance) / vp.distance});
    CHECK(back.azimuth >= 0.0);
    CHECK(back.azimuth < 2 * kPi);
    CHECK(back.theta > -kPi);
    CHECK(back.theta <= kPi);
  }
  INFO("worst round-trip error " << worst);
  CHECK(worst < 1e-12);
}

TEST_CASE("at the elevation poles only the combined in-plane angle survives", "[core][viewpoint]") {
  for (double e : {kPi / 2, -kPi / 2}) {
    const dinemo::Pascal3DViewpointd vp{0.7, e, 0.2, 5.0};
    const auto back = dinemo::PoseToViewpoint(dinemo::ViewpointToPose(vp));
    CHECK(back.azimuth == 0.0);
    CHECK(back.elevation == Approx(e).margin(1e-12));
    // Same rotation, so the same camera, whatever the split between azimuth and theta.
    CHECK(dinemo::GeodesicError(dinemo::ViewpointRotation(vp), dinemo::ViewpointRotation(back)) ==
          Approx(0).margin(1e-9));
  }
}

TEST_CASE("NeMo crop and feature-map cameras", "[core][viewpoint]") {
  const auto cam = dinemo::Pascal3DCamera(1.0, 3000.0, 256.7, 165.5, 500, 334);
  const double d = 5.8951;
  const auto window = dinemo::NemoCropWindow(cam, d, 256, 672);
  CHECK(window.scale == Approx(d / 5.0));
  const auto crop = window.Apply(cam);
  CHECK(crop.cx == Approx(336.0));
  CHECK(crop.cy == Approx(128.0));
  CHECK(crop.fx == Approx(3000.0 * d / 5.0));
  const auto fm = crop.FeatureMap(8);
  CHECK(fm.width == 84);
  CHECK(fm.height == 32);
  CHECK(fm.cx == Approx(42.0));
  // A point projects in the crop where the rescaled-and-shifted original projection lands.
  const dinemo::Pascal3DViewpointd vp{4.65, -0.08, 0.0, d};
  const Eigen::Vector3d Xc = dinemo::ViewpointToPose(vp) * Eigen::Vector3d(0.1, 0.2, 0.05);
  CHECK((crop.Project(Xc) - window.Map(cam.Project(Xc))).norm() == Approx(0).margin(1e-9));
  CHECK_THROWS_AS(dinemo::NemoCropWindow(cam, -1.0, 256, 672), dinemo::Error);
}
