// Interpolation (vs a naive Eigen twin), its adjoint, and the fixed-face pose derivatives (analytic
// vs central finite differences vs ceres::Jet).
#if DINEMO_TEST_WITH_CERES
// glog (through Ceres) defines CHECK; Catch's must win, so Ceres comes first.
#include <ceres/jet.h>
#include <ceres/rotation.h>
#endif
#include <catch2/catch.hpp>

#include <random>

#include "dinemo/render/interpolate.hpp"
#include "dinemo/render/pose_jacobian.hpp"
#include "render_test_util.hpp"

using dinemo::PinholeCamerad;
using dinemo::RasterBuffers;
using dinemo::Rigid3d;

namespace {
struct Scene {
  dinemo::TriangleMesh<double> mesh = dinemo::test::Icosphere(2);
  PinholeCamerad cam{40.0, 42.0, 24.3, 17.8, 48, 36};
  Rigid3d pose;
  RasterBuffers raster;
  explicit Scene(unsigned seed) {
    std::mt19937 rng(seed);
    pose = Rigid3d(dinemo::test::RandomRotation(rng), Eigen::Vector3d(0.1, -0.05, 3.0));
    dinemo::Rasterize(mesh, pose, cam, {}, raster);
  }
};

// Left twist applied with an exact rotation: Exp(ξ)·T to first order in ξ.
Rigid3d Perturb(const Rigid3d& T, const Eigen::Matrix<double, 6, 1>& xi) {
  const Eigen::Vector3d w = xi.tail<3>();
  const double a = w.norm();
  const Eigen::Matrix3d R = a > 0 ? Eigen::AngleAxisd(a, w / a).toRotationMatrix() : Eigen::Matrix3d::Identity();
  return Rigid3d(R, xi.head<3>().eval()) * T;
}
}  // namespace

TEST_CASE("Interpolate matches a naive per-pixel sum for D = 1, 3, 128", "[render][interp]") {
  Scene s(1);
  std::mt19937 rng(2);
  std::normal_distribution<double> N(0.0, 1.0);
  for (int D : {1, 3, 128}) {
    CAPTURE(D);
    Eigen::MatrixXd attrs(s.mesh.NumVertices(), D);  // column-major on purpose: Ref copies
    for (Eigen::Index i = 0; i < attrs.size(); ++i) attrs.data()[i] = N(rng);
    dinemo::RowMajorMatrixX<double> out(s.raster.NumPixels(), D);
    dinemo::Interpolate(s.raster, s.mesh.faces, attrs, out, 2);
    double worst = 0;
    std::size_t covered = 0;
    for (std::size_t p = 0; p < s.raster.NumPixels(); ++p) {
      Eigen::RowVectorXd expect = Eigen::RowVectorXd::Zero(D);
      const int f = s.raster.face_id[p];
      if (f >= 0) {
        ++covered;
        for (int k = 0; k < 3; ++k)
          expect += static_cast<double>(s.raster.bary[3 * p + static_cast<std::size_t>(k)]) *
                    attrs.row(s.mesh.faces(f, k));
      }
      worst = std::max(worst, (out.row(static_cast<Eigen::Index>(p)) - expect).cwiseAbs().maxCoeff());
    }
    CHECK(covered > 300);
    CHECK(worst < 1e-12);
  }
  // float attributes, row-major input
  dinemo::RowMajorMatrixX<float> fa = dinemo::RowMajorMatrixX<float>::Random(s.mesh.NumVertices(), 5);
  dinemo::RowMajorMatrixX<float> fo(s.raster.NumPixels(), 5);
  dinemo::Interpolate(s.raster, s.mesh.faces, fa, fo);
  dinemo::RowMajorMatrixX<double> dout(s.raster.NumPixels(), 5);
  dinemo::Interpolate(s.raster, s.mesh.faces, fa.cast<double>(), dout);
  CHECK((fo.cast<double>() - dout).cwiseAbs().maxCoeff() < 1e-5);
}

TEST_CASE("InterpolateTranspose is the adjoint of Interpolate", "[render][interp]") {
  Scene s(3);
  const Eigen::Index D = 7;
  const dinemo::RowMajorMatrixX<double> A = dinemo::RowMajorMatrixX<double>::Random(s.mesh.NumVertices(), D);
  const dinemo::RowMajorMatrixX<double> G = dinemo::RowMajorMatrixX<double>::Random(s.raster.NumPixels(), D);
  dinemo::RowMajorMatrixX<double> IA(s.raster.NumPixels(), D);
  dinemo::Interpolate(s.raster, s.mesh.faces, A, IA);
  dinemo::RowMajorMatrixX<double> GT = dinemo::RowMajorMatrixX<double>::Constant(s.mesh.NumVertices(), D, 0.5);
  dinemo::InterpolateTranspose(s.raster, s.mesh.faces, G, GT);
  GT.array() -= 0.5;  // it accumulates
  const double lhs = (IA.array() * G.array()).sum(), rhs = (A.array() * GT.array()).sum();
  CHECK(lhs == Approx(rhs).epsilon(1e-12));
  CHECK(std::abs(lhs) > 1.0);
}

TEST_CASE("Interpolate rejects mismatched shapes", "[render][interp]") {
  Scene s(4);
  Eigen::MatrixXd attrs = Eigen::MatrixXd::Zero(s.mesh.NumVertices() - 1, 2);
  dinemo::RowMajorMatrixX<double> out(s.raster.NumPixels(), 2);
  CHECK_THROWS_WITH(dinemo::Interpolate(s.raster, s.mesh.faces, attrs, out), Catch::Contains("attribute rows"));
  attrs.resize(s.mesh.NumVertices(), 3);
  CHECK_THROWS_WITH(dinemo::Interpolate(s.raster, s.mesh.faces, attrs, out), Catch::Contains("columns"));
  dinemo::RowMajorMatrixX<double> small(10, 3);
  CHECK_THROWS_WITH(dinemo::Interpolate(s.raster, s.mesh.faces, attrs, small), Catch::Contains("H*W"));
}

TEST_CASE("PerspectiveBarycentrics reproduces the rasteriser's barycentrics", "[render][jacobian]") {
  Scene s(5);
  double worst = 0;
  std::size_t n = 0, loose = 0;
  for (int r = 0; r < s.cam.height; ++r)
    for (int c = 0; c < s.cam.width; ++c) {
      const std::size_t p = static_cast<std::size_t>(r * s.cam.width + c);
      const int f = s.raster.face_id[p];
      if (f < 0) continue;
      const Eigen::Vector3d b = dinemo::FaceBarycentricsAtPixel(
          s.pose, s.mesh.Vertex(s.mesh.faces(f, 0)), s.mesh.Vertex(s.mesh.faces(f, 1)),
          s.mesh.Vertex(s.mesh.faces(f, 2)), s.cam, Eigen::Vector2d(c + 0.5, r + 0.5));
      double e = 0;
      for (int k = 0; k < 3; ++k)
        e = std::max(e, std::abs(b[k] - s.raster.bary[3 * p + static_cast<std::size_t>(k)]));
      worst = std::max(worst, e);
      ++n;
      loose += e > 2e-3;
    }
  // The rasteriser snaps vertices to 1/256 px: small or edge-on faces (a few px) move by ~1e-2.
  CHECK(n > 300);
  CHECK(loose <= n / 50);
  CHECK(worst < 0.03);
}

TEST_CASE("pose Jacobian of an interpolated value: analytic vs central differences vs Jet",
          "[render][jacobian]") {
  Scene s(6);
  std::mt19937 rng(7);
  const Eigen::Index D = 4;
  const Eigen::MatrixXd attrs = Eigen::MatrixXd::Random(s.mesh.NumVertices(), D);
  std::size_t tested = 0;
  double worst_fd = 0, worst_jet = 0;
  for (int r = 1; r < s.cam.height; r += 3)
    for (int c = 1; c < s.cam.width; c += 3) {
      const std::size_t p = static_cast<std::size_t>(r * s.cam.width + c);
      const int f = s.raster.face_id[p];
      if (f < 0) continue;
      ++tested;
      const Eigen::Vector3d v0 = s.mesh.Vertex(s.mesh.faces(f, 0)), v1 = s.mesh.Vertex(s.mesh.faces(f, 1)),
                            v2 = s.mesh.Vertex(s.mesh.faces(f, 2));
      Eigen::MatrixXd a(3, D);
      for (int k = 0; k < 3; ++k) a.row(k) = attrs.row(s.mesh.faces(f, k));
      const Eigen::Vector2d uv(c + 0.5, r + 0.5);
      Eigen::VectorXd value;
      Eigen::Matrix<double, Eigen::Dynamic, 6> J;
      dinemo::InterpolatedValuePoseJacobian(s.pose, v0, v1, v2, s.cam, uv, a, value, J);
      // Value: the interpolated attribute at the pixel.
      const Eigen::Vector3d b = dinemo::FaceBarycentricsAtPixel(s.pose, v0, v1, v2, s.cam, uv);
      CHECK((value - a.transpose() * b).norm() < 1e-12);
      // Central differences.
      const double h = 1e-6;
      Eigen::Matrix<double, Eigen::Dynamic, 6> Jfd(D, 6);
      for (int k = 0; k < 6; ++k) {
        Eigen::Matrix<double, 6, 1> xi = Eigen::Matrix<double, 6, 1>::Zero();
        xi[k] = h;
        const Eigen::Vector3d bp = dinemo::FaceBarycentricsAtPixel(Perturb(s.pose, xi), v0, v1, v2, s.cam, uv);
        const Eigen::Vector3d bm = dinemo::FaceBarycentricsAtPixel(Perturb(s.pose, -xi), v0, v1, v2, s.cam, uv);
        Jfd.col(k) = a.transpose() * (bp - bm) / (2 * h);
      }
      worst_fd = std::max(worst_fd, (J - Jfd).cwiseAbs().maxCoeff() / (1.0 + J.cwiseAbs().maxCoeff()));
#if DINEMO_TEST_WITH_CERES
      using Jet = ceres::Jet<double, 6>;
      Eigen::Matrix<Jet, 3, 1> w, t;
      for (int k = 0; k < 3; ++k) {
        t[k] = Jet(0.0, k);
        w[k] = Jet(0.0, 3 + k);
      }
      Eigen::Matrix<Jet, 3, 3> R;
      ceres::AngleAxisToRotationMatrix(w.data(), ceres::ColumnMajorAdapter3x3(R.data()));
      // Jet path through the camera-frame function: P' = R (T p) + t.
      Eigen::Matrix<Jet, 3, 1> P[3];
      const Eigen::Vector3d vs[3] = {v0, v1, v2};
      for (int k = 0; k < 3; ++k) P[k] = R * (s.pose * vs[k]).cast<Jet>() + t;
      const Eigen::Matrix<Jet, 3, 1> bj = dinemo::PerspectiveBarycentrics<Jet>(P[0], P[1], P[2], s.cam, uv);
      Eigen::Matrix<double, 3, 6> dbj;
      for (int k = 0; k < 3; ++k) dbj.row(k) = bj[k].v.transpose();
      worst_jet = std::max(worst_jet, (J - a.transpose() * dbj).cwiseAbs().maxCoeff());
      // And through a Jet pose (what a Ceres functor would do).
      const dinemo::Rigid3<Jet> T_jet = dinemo::Rigid3<Jet>(R, t) * s.pose.Cast<Jet>();
      const Eigen::Matrix<Jet, 3, 1> bt = dinemo::FaceBarycentricsAtPixel(T_jet, v0, v1, v2, s.cam, uv);
      for (int k = 0; k < 3; ++k) CHECK((bt[k].v - bj[k].v).norm() < 1e-9);
#endif
    }
  CHECK(tested > 20);
  CHECK(worst_fd < 1e-6);
#if DINEMO_TEST_WITH_CERES
  CHECK(worst_jet < 1e-10);
#else
  WARN("ceres not found: the Jet comparison did not run");
#endif
}
