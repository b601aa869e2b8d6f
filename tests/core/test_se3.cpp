// core/se3.hpp: Hat/Vee against the cross product, ExpSE3 against the matrix exponential of the
// 4×4 twist matrix (Eigen's MatrixFunctions, an independent series/Padé evaluation), and the
// first-order motion ρ + φ × P that every pose gradient of the library assumes.
#include <catch2/catch.hpp>

#include <unsupported/Eigen/MatrixFunctions>

#include <random>

#include "dinemo/core/se3.hpp"

using dinemo::ExpSE3;
using dinemo::Hat;
using dinemo::Vee;

TEST_CASE("Hat is the cross product and Vee inverts it", "[core][se3]") {
  std::mt19937 rng(3);
  std::normal_distribution<double> n;
  for (int k = 0; k < 20; ++k) {
    const Eigen::Vector3d w(n(rng), n(rng), n(rng)), v(n(rng), n(rng), n(rng));
    CHECK((Hat(w) * v - w.cross(v)).norm() < 1e-14);
    CHECK((Hat(w) + Hat(w).transpose()).norm() == 0.0);
    CHECK((Vee(Hat(w)) - w).norm() == 0.0);
  }
}

TEST_CASE("ExpSE3 equals the matrix exponential of the twist", "[core][se3]") {
  std::mt19937 rng(5);
  std::normal_distribution<double> n;
  for (const double scale : {1e-9, 1e-4, 0.3, 1.0, 3.0}) {
    for (int k = 0; k < 10; ++k) {
      Eigen::Matrix<double, 6, 1> xi;
      for (int i = 0; i < 6; ++i) xi[i] = scale * n(rng);
      Eigen::Matrix4d X = Eigen::Matrix4d::Zero();
      X.topLeftCorner<3, 3>() = Hat(Eigen::Vector3d(xi.tail<3>()));
      X.topRightCorner<3, 1>() = xi.head<3>();
      const Eigen::Matrix4d E = X.exp();
      const dinemo::Rigid3d T = ExpSE3(xi);
      CAPTURE(scale, k);
      CHECK((T.RotationMatrix() - E.topLeftCorner<3, 3>()).norm() < 1e-12);
      CHECK((T.translation() - E.topRightCorner<3, 1>()).norm() < 1e-12);
    }
  }
}

TEST_CASE("Exp(t ξ) moves a point by t (ρ + φ × P) to first order", "[core][se3]") {
  Eigen::Matrix<double, 6, 1> xi;
  xi << 0.2, -0.1, 0.4, 0.3, -0.7, 0.5;
  const dinemo::Rigid3d T(Eigen::Quaterniond(0.9, 0.1, -0.3, 0.2), Eigen::Vector3d(0.1, 0.2, 5.0));
  const Eigen::Vector3d p_obj(0.3, -0.2, 0.1);
  const Eigen::Vector3d P = T * p_obj;
  const double h = 1e-6;
  const Eigen::Vector3d fd = ((ExpSE3<double>(h * xi) * T) * p_obj - (ExpSE3<double>(-h * xi) * T) * p_obj) / (2 * h);
  const Eigen::Vector3d expected = xi.head<3>() + Eigen::Vector3d(xi.tail<3>()).cross(P);
  CHECK((fd - expected).norm() < 1e-8);
}
