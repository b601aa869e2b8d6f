// Rigid3 and PinholeCamera over float, double and ceres::Jet.
#include <catch2/catch.hpp>

#include <random>

#include "dinemo/core.hpp"
#if DINEMO_TEST_WITH_CERES
#include <ceres/jet.h>
#endif

namespace {

template <typename Scalar>
dinemo::Rigid3<Scalar> RandomPose(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Quaterniond q(n(rng), n(rng), n(rng), n(rng));
  q.normalize();
  return dinemo::Rigid3<double>(q, Eigen::Vector3d(n(rng), n(rng), n(rng))).Cast<Scalar>();
}

template <typename Scalar>
double Tol() {
  return std::is_same_v<Scalar, float> ? 1e-5 : 1e-12;
}

}  // namespace

// Compile every member for every Scalar (Sophus' explicit-instantiation trick).
template class dinemo::Rigid3<double>;
template class dinemo::Rigid3<float>;
template struct dinemo::PinholeCamera<double>;
template struct dinemo::PinholeCamera<float>;
template struct dinemo::TriangleMesh<double>;
template struct dinemo::TriangleMesh<float>;
template struct dinemo::NeuralMesh<float, 128>;
template struct dinemo::NeuralMesh<double, Eigen::Dynamic>;
#if DINEMO_TEST_WITH_CERES
template class dinemo::Rigid3<ceres::Jet<double, 6>>;
template struct dinemo::PinholeCamera<ceres::Jet<double, 4>>;
template struct dinemo::TriangleMesh<ceres::Jet<double, 3>>;
#endif

TEMPLATE_TEST_CASE("Rigid3 composition, inverse and action agree with 4x4 matrices", "[core][pose]",
                   float, double) {
  using S = TestType;
  std::mt19937 rng(7);
  for (int trial = 0; trial < 50; ++trial) {
    const auto T_a_b = RandomPose<S>(rng);
    const auto T_b_c = RandomPose<S>(rng);
    const Eigen::Matrix<S, 3, 1> p = Eigen::Matrix<double, 3, 1>::Random().cast<S>();
    const auto T_a_c = T_a_b * T_b_c;
    const Eigen::Matrix<S, 4, 4> M = T_a_b.Matrix() * T_b_c.Matrix();
    CHECK((T_a_c.Matrix() - M).norm() == Approx(0).margin(10 * Tol<S>()));
    CHECK(((T_a_c * p) - (T_a_b * (T_b_c * p))).norm() == Approx(0).margin(10 * Tol<S>()));
    const auto I = T_a_b * T_a_b.Inverse();
    CHECK((I.Matrix() - Eigen::Matrix<S, 4, 4>::Identity()).norm() == Approx(0).margin(10 * Tol<S>()));
    CHECK((T_a_b.InverseTranslation() - T_a_b.Inverse().translation()).norm() ==
          Approx(0).margin(10 * Tol<S>()));
  }
}

TEST_CASE("PinholeCamera projects, unprojects, scales, crops and strides", "[core][camera]") {
  const dinemo::PinholeCamerad cam{3000.0, 3000.0, 256.7, 165.5, 500, 334};
  const Eigen::Vector3d p(0.3, -0.2, 6.0);
  const Eigen::Vector2d uv = cam.Project(p);
  CHECK(uv.x() == Approx(3000.0 * 0.3 / 6.0 + 256.7));
  CHECK(uv.y() == Approx(3000.0 * -0.2 / 6.0 + 165.5));
  const Eigen::Vector3d ray = cam.Unproject(uv);
  CHECK((ray * 6.0 - p).norm() == Approx(0).margin(1e-12));

  // A stride-8 feature map of an (H, W) = (256, 672) crop centred at the principal point has
  // focal 3000/8 = 375 and its principal point at the centre of the (32, 84) map.
  const dinemo::PinholeCamerad crop{3000.0, 3000.0, 336.0, 128.0, 672, 256};
  const auto fm = crop.FeatureMap(8);
  CHECK(fm.fx == 375.0);
  CHECK(fm.cx == 42.0);
  CHECK(fm.cy == 16.0);
  CHECK(fm.width == 84);
  CHECK(fm.height == 32);
  // Feature-map coordinates are image coordinates divided by the stride.
  CHECK((fm.Project(p) - crop.Project(p) / 8.0).norm() == Approx(0).margin(1e-12));

  const auto c2 = cam.Scaled(2.0).Cropped(10.0, 20.0, 100, 50);
  CHECK((c2.Project(p) - (cam.Project(p) * 2.0 - Eigen::Vector2d(10.0, 20.0))).norm() ==
        Approx(0).margin(1e-9));
  CHECK_THROWS_AS(cam.FeatureMap(0), dinemo::Error);
  dinemo::PinholeCamerad bad = cam;
  bad.fx = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_WITH(bad.Check("cli --camera"), Catch::Contains("cli --camera") && Catch::Contains("focal"));
}

#if DINEMO_TEST_WITH_CERES
TEST_CASE("Rigid3 and projection carry Jet derivatives equal to finite differences", "[core][jet]") {
  using J = ceres::Jet<double, 3>;
  const dinemo::PinholeCamerad cam{500.0, 480.0, 320.0, 240.0, 640, 480};
  std::mt19937 rng(3);
  const auto T = RandomPose<double>(rng);
  const Eigen::Vector3d p0(0.1, 0.2, 4.0);
  Eigen::Matrix<J, 3, 1> pj;
  for (int k = 0; k < 3; ++k) pj[k] = J(p0[k], k);
  const dinemo::Rigid3<J> Tj = T.Cast<J>();
  const auto proj = [&](const Eigen::Vector3d& p) {
    Eigen::Vector3d q = T * p;
    q.z() = std::abs(q.z()) + 3.0;  // keep in front of the camera
    return cam.Project(q);
  };
  Eigen::Matrix<J, 3, 1> qj = Tj * pj;
  using std::abs;
  qj.z() = abs(qj.z()) + J(3.0);
  const Eigen::Matrix<J, 2, 1> uvj = cam.Cast<J>().Project(qj);
  const double h = 1e-6;
  for (int k = 0; k < 3; ++k) {
    Eigen::Vector3d dp = Eigen::Vector3d::Zero();
    dp[k] = h;
    const Eigen::Vector2d fd = (proj(p0 + dp) - proj(p0 - dp)) / (2 * h);
    CHECK(uvj.x().v[k] == Approx(fd.x()).epsilon(1e-6));
    CHECK(uvj.y().v[k] == Approx(fd.y()).epsilon(1e-6));
  }
}
#endif
