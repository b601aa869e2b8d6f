// Textured rendering of CAD models (render/textured_shading.hpp) against the analytic picture of
// a fronto-parallel square: base colour × linear vertex colour × bilinear texture in linear light
// × head-light Lambert, every pixel computed here from the pixel ray, not from the rasteriser.
#include <catch2/catch.hpp>

#include <array>
#include <cmath>

#include "dinemo/render/textured_shading.hpp"

namespace {

// The square x, y ∈ [−0.5, 0.5] at z = 0, two triangles, texture coordinates (x + 0.5, y + 0.5),
// vertex colours linear in (x, y) so that interpolation reproduces them exactly.
dinemo::TexturedMesh Square() {
  dinemo::TexturedMesh m;
  m.mesh.vertices.resize(4, 3);
  m.mesh.vertices << -0.5, -0.5, 0, 0.5, -0.5, 0, 0.5, 0.5, 0, -0.5, 0.5, 0;
  m.mesh.faces.resize(2, 3);
  m.mesh.faces << 0, 1, 2, 0, 2, 3;
  m.vertex_colours.resize(4, 3);
  for (int i = 0; i < 4; ++i) {
    const double x = m.mesh.vertices(i, 0), y = m.mesh.vertices(i, 1);
    m.vertex_colours.row(i) << static_cast<float>(0.5 + 0.4 * x), static_cast<float>(0.5 + 0.4 * y), 0.7f;
  }
  m.materials = {{Eigen::Vector3f(0.9f, 0.8f, 1.0f), 0}};
  m.face_material = {0, 0};
  m.corner_uv.resize(6, 2);
  for (int f = 0; f < 2; ++f)
    for (int k = 0; k < 3; ++k) {
      const auto v = m.mesh.faces(f, k);
      m.corner_uv.row(3 * f + k) << static_cast<float>(m.mesh.vertices(v, 0) + 0.5),
          static_cast<float>(m.mesh.vertices(v, 1) + 0.5);
    }
  m.textures = {{2, 2, {255, 0, 0, 0, 255, 0, 0, 0, 255, 200, 200, 60}}};
  return m;
}

// glTF's sampler by hand: texel centres at half-integers, repeat wrapping, bilinear in linear
// light.
Eigen::Vector3d SampleByHand(const dinemo::Texture& t, double u, double v) {
  const auto texel = [&](int r, int c) {
    r = ((r % t.height) + t.height) % t.height;
    c = ((c % t.width) + t.width) % t.width;
    const auto* p = &t.rgb[3 * (static_cast<std::size_t>(r) * t.width + c)];
    return Eigen::Vector3d(dinemo::SrgbToLinear(p[0]), dinemo::SrgbToLinear(p[1]), dinemo::SrgbToLinear(p[2]));
  };
  const double x = u * t.width - 0.5, y = v * t.height - 0.5;
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  const double ax = x - x0, ay = y - y0;
  return (1 - ay) * ((1 - ax) * texel(y0, x0) + ax * texel(y0, x0 + 1)) +
         ay * ((1 - ax) * texel(y0 + 1, x0) + ax * texel(y0 + 1, x0 + 1));
}

}  // namespace

TEST_CASE("ShadeTexturedMesh: a fronto-parallel textured square, pixel by pixel", "[render][texture]") {
  const dinemo::TexturedMesh square = Square();
  const dinemo::PinholeCamerad cam{100, 100, 50, 50, 100, 100};
  const dinemo::Rigid3d T(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 2));
  const double ambient = 0.3;
  std::vector<Eigen::Vector3d> image(100 * 100, Eigen::Vector3d::Constant(-1));
  dinemo::RasterBuffers raster;
  dinemo::ShadeTexturedMesh(square, dinemo::SurfaceColourSampler(square), T, cam, ambient, raster, image);
  int inside = 0;
  double worst = 0;
  for (int r = 0; r < 100; ++r) {
    for (int c = 0; c < 100; ++c) {
      const Eigen::Vector3d& got = image[static_cast<std::size_t>(r) * 100 + c];
      // The pixel ray meets z = 0 of the object at (x, y) = 2 (pixel − centre) / f.
      const double x = 2 * (c + 0.5 - 50) / 100, y = 2 * (r + 0.5 - 50) / 100;
      if (std::abs(x) > 0.49 || std::abs(y) > 0.49) {  // off the square, or on its edge pixels
        if (std::abs(x) > 0.51 || std::abs(y) > 0.51) CHECK(got == Eigen::Vector3d::Constant(-1));
        continue;
      }
      ++inside;
      const Eigen::Vector3d vertex_colour(0.5 + 0.4 * x, 0.5 + 0.4 * y, 0.7);
      const double lambert = 1.0 / Eigen::Vector3d(x / 2, y / 2, 1).norm();
      const Eigen::Vector3d expected = vertex_colour.cwiseProduct(Eigen::Vector3d(0.9, 0.8, 1.0))
                                           .cwiseProduct(SampleByHand(square.textures[0], x + 0.5, y + 0.5)) *
                                       (ambient + (1 - ambient) * lambert);
      worst = std::max(worst, (got - expected).cwiseAbs().maxCoeff());
    }
  }
  CHECK(inside > 2000);
  CHECK(worst < 2e-6);
}

TEST_CASE("TexturedMeshRenderer: gamma-encoded bytes and the background, white without appearance",
          "[render][texture]") {
  dinemo::TexturedMesh plain = Square();
  plain.vertex_colours.resize(0, 3);
  plain.materials.clear();
  plain.face_material.clear();
  plain.textures.clear();
  CHECK_FALSE(plain.HasAppearance());
  const dinemo::PinholeCamerad cam{100, 100, 50, 50, 100, 100};
  const dinemo::Rigid3d T(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 2));
  dinemo::TexturedMeshRenderer render(plain, {.ambient = 0.5, .background = 0.2});
  std::vector<std::uint8_t> rgb;
  render(T, cam, rgb);
  REQUIRE(rgb.size() == 100 * 100 * 3);
  CHECK(rgb[0] == dinemo::EncodeGamma(0.2));
  // The centre pixel's ray is (almost) the normal: white × (0.5 + 0.5 · 1).
  const std::size_t centre = 3 * (50 * 100 + 50);
  const double lambert = 1.0 / Eigen::Vector3d(0.005, 0.005, 1).norm();
  for (int k = 0; k < 3; ++k) CHECK(rgb[centre + static_cast<std::size_t>(k)] == dinemo::EncodeGamma(0.5 + 0.5 * lambert));
  dinemo::TexturedMesh bad = Square();
  bad.materials[0].texture = 3;
  CHECK_THROWS_WITH(dinemo::TexturedMeshRenderer(bad), Catch::Contains("refers to texture 3"));
}
