// Bilinear / bicubic sampling of feature maps: exact values at pixel centres, exact reproduction of
// affine functions, derivatives against central differences, the Jet overload against the double
// one, and the bicubic sampler against ceres::BiCubicInterpolator (an independent implementation).
#ifdef DINEMO_TEST_WITH_CERES
#include "ceres_before_catch.hpp"
#endif
#include <catch2/catch.hpp>

#include <random>

#include "dinemo/core/feature_map.hpp"


using dinemo::BicubicSampler;
using dinemo::BilinearSampler;
using dinemo::FeatureMap;

namespace {
FeatureMap<float> RandomMap(int h, int w, int d, unsigned seed) {
  FeatureMap<float> m(h, w, d);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1, 1);
  for (std::size_t i = 0; i < m.NumPixels() * d; ++i) m.data()[i] = u(rng);
  return m;
}
}  // namespace

TEST_CASE("bilinear sampling is exact at pixel centres and for affine maps", "[likelihood][sampling]") {
  const auto m = RandomMap(5, 7, 3, 1);
  BilinearSampler<float> s(m);
  double f[3];
  for (int r = 0; r < 5; ++r)
    for (int c = 0; c < 7; ++c) {
      s.Evaluate(c + 0.5, r + 0.5, f);
      for (int k = 0; k < 3; ++k) CHECK(f[k] == Approx(m.At(r, c)(k)).margin(1e-7));
    }
  // F(u, v) = 2u − 3v + 1 on the pixel centres: bilinear reproduces it anywhere inside.
  FeatureMap<float> a(6, 9, 1);
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 9; ++c) a.At(r, c)(0) = static_cast<float>(2 * (c + 0.5) - 3 * (r + 0.5) + 1);
  BilinearSampler<float> sa(a);
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> uu(0.5, 8.5), vv(0.5, 5.5);
  for (int i = 0; i < 50; ++i) {
    const double u = uu(rng), v = vv(rng);
    double val, du, dv;
    sa.Evaluate(u, v, &val, &du, &dv);
    CHECK(val == Approx(2 * u - 3 * v + 1).margin(1e-5));
    CHECK(du == Approx(2.0).margin(1e-5));
    CHECK(dv == Approx(-3.0).margin(1e-5));
  }
  // Clamped border: constant continuation, zero derivative across it.
  double val, du, dv;
  sa.Evaluate(-3.0, 2.0, &val, &du, &dv);
  CHECK(val == Approx(2 * 0.5 - 3 * 2.0 + 1).margin(1e-5));
  CHECK(du == 0.0);
}

TEMPLATE_TEST_CASE("sampler derivatives match central differences", "[likelihood][sampling]",
                   BilinearSampler<float>, BicubicSampler<float>) {
  const auto m = RandomMap(6, 8, 4, 3);
  TestType s(m.View());
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> uu(-1.0, 9.0), vv(-1.0, 7.0);
  const double h = 1e-6;
  for (int i = 0; i < 100; ++i) {
    const double u = uu(rng), v = vv(rng);
    // Stay off the bilinear kinks (grid lines through pixel centres), where the derivative jumps.
    if (std::abs(u - 0.5 - std::round(u - 0.5)) < 1e-3 || std::abs(v - 0.5 - std::round(v - 0.5)) < 1e-3)
      continue;
    double f[4], du[4], dv[4], fp[4], fm[4];
    s.Evaluate(u, v, f, du, dv);
    s.Evaluate(u + h, v, fp);
    s.Evaluate(u - h, v, fm);
    for (int k = 0; k < 4; ++k) CHECK(du[k] == Approx((fp[k] - fm[k]) / (2 * h)).margin(1e-6));
    s.Evaluate(u, v + h, fp);
    s.Evaluate(u, v - h, fm);
    for (int k = 0; k < 4; ++k) CHECK(dv[k] == Approx((fp[k] - fm[k]) / (2 * h)).margin(1e-6));
  }
}

TEST_CASE("sampler rejects an empty map", "[likelihood][sampling]") {
  dinemo::FeatureMapView<const float> empty;
  CHECK_THROWS_AS(BilinearSampler<float>(empty), dinemo::Error);
}

#ifdef DINEMO_TEST_WITH_CERES
TEST_CASE("Jet overload carries the chain rule", "[likelihood][sampling]") {
  using J = ceres::Jet<double, 2>;
  const auto m = RandomMap(6, 8, 4, 5);
  BilinearSampler<float> s(m);
  std::vector<double> scratch(12);
  // u = 2 + 3x + y, v = 1.3 − x + 2y at (x, y) = (0.7, 0.4).
  const J x(0.7, 0), y(0.4, 1);
  const J u = 2.0 + 3.0 * x + y, v = 1.3 - x + 2.0 * y;
  J f[4];
  s.Evaluate(u, v, f, scratch.data());
  double val[4], du[4], dv[4];
  s.Evaluate(u.a, v.a, val, du, dv);
  for (int k = 0; k < 4; ++k) {
    CHECK(f[k].a == Approx(val[k]));
    CHECK(f[k].v[0] == Approx(3 * du[k] - dv[k]));
    CHECK(f[k].v[1] == Approx(du[k] + 2 * dv[k]));
  }
}

TEST_CASE("bicubic sampler equals ceres::BiCubicInterpolator", "[likelihood][sampling]") {
  const int H = 7, W = 9, D = 3;
  const auto m = RandomMap(H, W, D, 6);
  std::vector<double> grid_values(m.values().begin(), m.values().end());
  ceres::Grid2D<double, D> grid(grid_values.data(), 0, H, 0, W);
  ceres::BiCubicInterpolator<ceres::Grid2D<double, D>> ref(grid);
  BicubicSampler<float> s(m);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> uu(-2.0, W + 2.0), vv(-2.0, H + 2.0);
  for (int i = 0; i < 200; ++i) {
    const double u = uu(rng), v = vv(rng);
    double f[D], du[D], dv[D], rf[D], rdr[D], rdc[D];
    s.Evaluate(u, v, f, du, dv);
    ref.Evaluate(v - 0.5, u - 0.5, rf, rdr, rdc);
    for (int k = 0; k < D; ++k) {
      CHECK(f[k] == Approx(rf[k]).margin(1e-6));
      CHECK(du[k] == Approx(rdc[k]).margin(1e-6));
      CHECK(dv[k] == Approx(rdr[k]).margin(1e-6));
    }
  }
}
#endif
