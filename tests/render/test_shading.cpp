// Shading outputs against the analytic sphere: mask, normals, head-light Lambertian.
#include <catch2/catch.hpp>

#include "dinemo/render/shading.hpp"
#include "render_test_util.hpp"

TEST_CASE("shading of a unit sphere matches the analytic sphere", "[render][shading]") {
  const auto mesh = dinemo::test::Icosphere(4);
  const dinemo::PinholeCamerad cam{60.0, 60.0, 32.0, 24.0, 64, 48};
  const dinemo::Rigid3d pose(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0.2, -0.1, 4.0));
  dinemo::RasterBuffers raster;
  dinemo::Rasterize(mesh, pose, cam, {}, raster);
  std::vector<std::uint8_t> mask;
  dinemo::SilhouetteMask(raster, mask);
  dinemo::ShadingOptions opt;
  opt.ambient = 0.0;
  opt.smooth = true;
  dinemo::RowMajorMatrixX<float> normals;
  dinemo::NormalMap(raster, mesh, pose, opt, normals);
  std::vector<float> shade;
  dinemo::LambertianHeadlight(raster, mesh, pose, cam, opt, shade);
  const Eigen::Vector3d C = pose.translation();
  double worst_n = 0, worst_s = 0;
  std::size_t hits = 0;
  for (int r = 0; r < cam.height; ++r)
    for (int c = 0; c < cam.width; ++c) {
      const std::size_t p = static_cast<std::size_t>(r * cam.width + c);
      CHECK(mask[p] == (raster.face_id[p] >= 0 ? 255 : 0));
      const Eigen::Vector3d d = cam.Unproject({c + 0.5, r + 0.5}).normalized();
      // Ray-sphere hit |t d − C| = 1.
      const double b = d.dot(C), disc = b * b - (C.squaredNorm() - 1.0);
      if (disc < 0.05) continue;  // skip the grazing rim, where the polytope differs most
      ++hits;
      REQUIRE(raster.face_id[p] >= 0);
      const Eigen::Vector3d X = (b - std::sqrt(disc)) * d, n = (X - C).normalized();
      worst_n = std::max(worst_n, (normals.row(static_cast<Eigen::Index>(p)).cast<double>().transpose() - n).norm());
      worst_s = std::max(worst_s, std::abs(shade[p] - std::abs(n.dot(-d))));
    }
  CHECK(hits > 500);
  CHECK(worst_n < 0.02);
  CHECK(worst_s < 0.02);
  // Flat normals are the face normals: unit length and facing the camera on a convex mesh.
  opt.smooth = false;
  dinemo::NormalMap(raster, mesh, pose, opt, normals);
  for (std::size_t p = 0; p < raster.NumPixels(); ++p) {
    if (raster.face_id[p] < 0) continue;
    const Eigen::Vector3d n = normals.row(static_cast<Eigen::Index>(p)).cast<double>().transpose();
    CHECK(n.norm() == Approx(1.0).epsilon(1e-5));
  }
  opt.ambient = 2.0;
  CHECK_THROWS_AS(dinemo::LambertianHeadlight(raster, mesh, pose, cam, opt, shade), dinemo::Error);
}
