// Vertex-projection score: the gain pyramid against block averages computed pixel by pixel, the
// four-dot sampler against BilinearSampler + dot product and central differences, the GEMM grid
// ranking against the per-vertex score, and the projected-area weights against the naive
// rasteriser's pixel count.
#include <catch2/catch.hpp>

#include <algorithm>
#include <numbers>
#include <random>

#include "dinemo/likelihood/vertex_score.hpp"
#include "synthetic_scene.hpp"

using namespace dinemo;

namespace {
using test::kDeg;

struct GainScene {
  NeuralMesh<float> nm = test::RandomNeuralMesh(16, 6, 5);
  PinholeCamerad cam = test::CarFeatureCamera();
  Pascal3DViewpointd truth{0.7, 0.35, 0.05, 5.0};
  test::SyntheticImage img = test::RenderSyntheticImage(nm, ViewpointToPose(truth), cam, 0.2, 6);
};

// The gains of the file comment: linear (with a mask, silhouette Z) or clamped (NeMo, and DINeMo
// without a mask when asked).
struct GainCase {
  const char* name;
  LikelihoodVariant variant;
  bool mask, clamp_unmasked, clamped;
};
constexpr GainCase kGainCases[] = {
    {"DINeMo, mask", LikelihoodVariant::kDinemo, true, true, false},
    {"DINeMo, no mask, linear", LikelihoodVariant::kDinemo, false, false, false},
    {"DINeMo, no mask, clamped", LikelihoodVariant::kDinemo, false, true, true},
    {"NeMo", LikelihoodVariant::kNemo, false, false, true},
};

LikelihoodImage Prepare(const GainScene& s, LikelihoodVariant variant, bool mask) {
  LikelihoodImage image;
  image.Prepare<Eigen::Dynamic>(s.img.features.View(), s.nm.background_features, {variant, 1.0},
                                mask ? &s.img.mask : nullptr);
  return image;
}
// The gain pyramid of `image` for one gain case.
VertexGainPyramid Pyramid(const LikelihoodImage& image, const GainScene& s, const GainCase& gc, int levels) {
  VertexGainPyramid pyr;
  pyr.Build(image, s.cam, levels, gc.clamp_unmasked);
  return pyr;
}

// SampleGain's (du, dv) at (u, v) against central differences, away from the kinks (grid lines
// through pixel centres, the border).
void CheckGainDerivatives(const GainLevel& L, const float* C, double u, double v, double du, double dv) {
  const double h = 1e-4;
  const double fu = u - 0.5 - std::floor(u - 0.5), fv = v - 0.5 - std::floor(v - 0.5);
  if (fu < 0.01 || fu > 0.99 || fv < 0.01 || fv > 0.99) return;
  const double gu = (SampleGain(L, C, u + h, v, nullptr, nullptr) - SampleGain(L, C, u - h, v, nullptr, nullptr)) / (2 * h);
  const double gv = (SampleGain(L, C, u, v + h, nullptr, nullptr) - SampleGain(L, C, u, v - h, nullptr, nullptr)) / (2 * h);
  CHECK(du == Approx(gu).margin(1e-5));
  CHECK(dv == Approx(gv).margin(1e-5));
}
// The h×w window of `full` at (r0, c0) as a level of its own (its camera shifted to match).
GainLevel SubLevel(const GainLevel& full, int h, int w, int r0, int c0) {
  GainLevel L;
  const int D = full.M.dim();
  L.M = FeatureMap<float>(h, w, D);
  L.b.resize(static_cast<std::size_t>(h * w));
  L.h.resize(L.b.size());
  L.clamped = full.clamped;
  L.camera = full.camera;
  L.camera.cx -= c0;
  L.camera.cy -= r0;
  L.camera.width = w;
  L.camera.height = h;
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const auto q = static_cast<std::size_t>((r0 + r) * full.M.width() + c0 + c);
      const auto p = static_cast<std::size_t>(r * w + c);
      std::copy_n(full.M.data() + q * static_cast<std::size_t>(D), D, L.M.data() + p * static_cast<std::size_t>(D));
      L.b[p] = full.b[q];
      L.h[p] = full.h[q];
    }
  return L;
}
}  // namespace

TEST_CASE("gain pyramid levels are block averages of m·F, b and h", "[likelihood][vertex_score]") {
  const GainScene s;
  for (const GainCase& gc : kGainCases) {
    CAPTURE(gc.name);
    const LikelihoodImage image = Prepare(s, gc.variant, gc.mask);
    const bool mask = gc.mask;
    VertexGainPyramid pyr;
    pyr.Build(image, s.cam, 4, gc.clamp_unmasked);
    REQUIRE(pyr.NumLevels() == 4);  // 32×84 → 16×42 → 8×21 → 4×10
    const auto& F = s.img.features;
    const int D = F.dim();
    for (int l = 0; l < pyr.NumLevels(); ++l) {
      const GainLevel& L = pyr.level(l);
      const int s2 = 1 << l;
      CHECK(L.M.height() == F.height() / s2);
      CHECK(L.M.width() == F.width() / s2);
      CHECK(L.camera.fx == Approx(s.cam.fx / s2));
      CHECK(L.camera.cx == Approx(s.cam.cx / s2));
      CHECK(L.clamped == gc.clamped);
      double max_err = 0;
      for (int r = 0; r < L.M.height(); ++r)
        for (int c = 0; c < L.M.width(); ++c) {
          double b = 0, h = 0;
          std::vector<double> m(static_cast<std::size_t>(D), 0.0);
          for (int i = 0; i < s2; ++i)
            for (int j = 0; j < s2; ++j) {
              const int rr = r * s2 + i, cc = c * s2 + j;
              const std::size_t p = static_cast<std::size_t>(rr) * F.width() + cc;
              const double w = mask ? (s.img.mask[p] ? 1.0 : 0.0) : 1.0;
              for (int k = 0; k < D; ++k) m[static_cast<std::size_t>(k)] += w * F.At(rr, cc)[k];
              b += mask ? 0.0 : image.clutter[p];
              h += gc.variant == LikelihoodVariant::kNemo ? std::max(-static_cast<double>(image.clutter[p]), 0.0) : 0.0;
            }
          const double inv = 1.0 / (s2 * s2);
          for (int k = 0; k < D; ++k)
            max_err = std::max(max_err, std::abs(m[static_cast<std::size_t>(k)] * inv - L.M.At(r, c)[k]));
          max_err = std::max(max_err, std::abs(b * inv - L.b[static_cast<std::size_t>(r) * L.M.width() + c]));
          max_err = std::max(max_err, std::abs(h * inv - L.h[static_cast<std::size_t>(r) * L.M.width() + c]));
        }
      CHECK(max_err < 1e-5);
    }
  }
  VertexGainPyramid pyr;
  CHECK_THROWS_AS(pyr.Build(Prepare(s, LikelihoodVariant::kDinemo, true), s.cam, 0), Error);
  CHECK_THROWS_AS(pyr.Build(Prepare(s, LikelihoodVariant::kDinemo, true), s.cam.Scaled(0.5), 2), Error);
}

TEST_CASE("SampleGain equals BilinearSampler then the dot product; derivatives match differences",
          "[likelihood][vertex_score]") {
  const GainScene s;
  const LikelihoodImage image = Prepare(s, LikelihoodVariant::kDinemo, false);
  VertexGainPyramid pyr;
  pyr.Build(image, s.cam, 2, false);
  const GainLevel& L = pyr.level(1);
  REQUIRE_FALSE(L.clamped);
  const BilinearSampler<float> sampler(L.M);
  FeatureMap<float> bmap(L.M.height(), L.M.width(), 1, L.b);
  const BilinearSampler<float> bsampler(bmap);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> U(-2.0, L.M.width() + 2.0), V(-2.0, L.M.height() + 2.0);
  std::vector<double> f(static_cast<std::size_t>(L.M.dim()));
  for (int trial = 0; trial < 200; ++trial) {
    const double u = U(rng), v = V(rng);
    const int i = trial * 5 % static_cast<int>(s.nm.NumVertices());
    const float* C = s.nm.vertex_features.row(i).data();
    double du = 0, dv = 0;
    const double g = SampleGain(L, C, u, v, &du, &dv);
    sampler.Evaluate(u, v, f.data());
    double ref = 0, bb = 0;
    for (int k = 0; k < L.M.dim(); ++k) ref += f[static_cast<std::size_t>(k)] * C[k];
    bsampler.Evaluate(u, v, &bb);
    CHECK(g == Approx(ref - bb).margin(1e-6));
    CheckGainDerivatives(L, C, u, v, du, dv);
  }
}

// The corner memo: along a random walk of small steps (staying in a cell, moving to a
// neighbour along one axis or diagonally, jumping far, leaving the map), SampleGain with one memo
// returns the value and derivatives of SampleGain without one, bit for bit; also on levels one
// pixel wide or high, where the two corners of that axis are one pixel.
TEST_CASE("SampleGain with a corner memo equals SampleGain without one, bit for bit", "[likelihood][vertex_score]") {
  const GainScene s;
  const LikelihoodImage image = Prepare(s, LikelihoodVariant::kDinemo, false);
  VertexGainPyramid pyr;
  pyr.Build(image, s.cam, 1, true);
  const GainLevel& full = pyr.level(0);
  const GainLevel column = SubLevel(full, full.M.height(), 1, 0, 3), row = SubLevel(full, 1, full.M.width(), 5, 0);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> step(-0.8, 0.8), unit(0.0, 1.0);
  for (const GainLevel* L : {&full, &column, &row}) {
    const float* C = s.nm.vertex_features.row(7).data();
    GainCorners memo;
    double u = 0.4 * L->M.width() + 0.3, v = 0.5 * L->M.height() + 0.2;
    int moves = 0, reuses = 0;
    for (int k = 0; k < 400; ++k) {
      if (unit(rng) < 0.05) {  // a jump, sometimes off the map
        u = (unit(rng) * 1.4 - 0.2) * L->M.width();
        v = (unit(rng) * 1.4 - 0.2) * L->M.height();
      } else {
        u += step(rng);
        v += step(rng);
      }
      const GainCorners before = memo;
      double du = 0, dv = 0, du_ref = 0, dv_ref = 0;
      const double g = SampleGain(*L, C, u, v, &du, &dv, &memo);
      const double g_ref = SampleGain(*L, C, u, v, &du_ref, &dv_ref);
      // After the first call: one that computed a gain the memo did not hold, or none.
      const bool computed = !std::equal(before.pixel, before.pixel + GainCorners::kSlots, memo.pixel);
      moves += k > 0 && computed;
      reuses += k > 0 && !computed;
      CHECK(g == g_ref);
      CHECK(du == du_ref);
      CHECK(dv == dv_ref);
    }
    INFO("moves " << moves << ", reuses " << reuses);
    CHECK(moves > 30);
    CHECK(reuses > 100);
  }
}

TEST_CASE("clamped SampleGain interpolates the per-pixel relu gains; derivatives match differences",
          "[likelihood][vertex_score]") {
  const GainScene s;
  for (const GainCase& gc : kGainCases) {
    if (!gc.clamped) continue;
    CAPTURE(gc.name);
    const VertexGainPyramid pyr = Pyramid(Prepare(s, gc.variant, gc.mask), s, gc, 2);
    const GainLevel& L = pyr.level(1);
    const int W = L.M.width(), H = L.M.height(), D = L.M.dim();
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> U(-2.0, W + 2.0), V(-2.0, H + 2.0);
    int negative_linear = 0;
    for (int trial = 0; trial < 200; ++trial) {
      const double u = U(rng), v = V(rng);
      const int i = trial * 7 % static_cast<int>(s.nm.NumVertices());
      const float* C = s.nm.vertex_features.row(i).data();
      // Per-pixel gain in double, then bilinear with pixel centres at +0.5 and a clamped border.
      const auto pixel_gain = [&](int r, int c) {
        const std::size_t p = static_cast<std::size_t>(r) * W + c;
        double lin = -static_cast<double>(L.b[p]);
        for (int k = 0; k < D; ++k) lin += static_cast<double>(L.M.At(r, c)[k]) * C[k];
        negative_linear += lin < 0;
        return std::max(lin, 0.0) - static_cast<double>(L.h[p]);
      };
      const double x = std::clamp(u - 0.5, 0.0, W - 1.0), y = std::clamp(v - 0.5, 0.0, H - 1.0);
      const int c0 = std::min(static_cast<int>(x), W - 2), r0 = std::min(static_cast<int>(y), H - 2);
      const double tx = x - c0, ty = y - r0;
      const double ref = (1 - ty) * ((1 - tx) * pixel_gain(r0, c0) + tx * pixel_gain(r0, c0 + 1)) +
                         ty * ((1 - tx) * pixel_gain(r0 + 1, c0) + tx * pixel_gain(r0 + 1, c0 + 1));
      double du = 0, dv = 0;
      CHECK(SampleGain(L, C, u, v, &du, &dv) == Approx(ref).margin(1e-6));
      CheckGainDerivatives(L, C, u, v, du, dv);
    }
    CHECK(negative_linear > 0);  // the clamp was exercised
  }
}

TEST_CASE("level-0 gain is the change of the dense pixel term when the pixel is covered", "[likelihood][vertex_score]") {
  const GainScene s;
  for (const GainCase& gc : kGainCases) {
    CAPTURE(gc.name);
    const LikelihoodImage image = Prepare(s, gc.variant, gc.mask);
    const VertexGainPyramid pyr = Pyramid(image, s, gc, 1);
    const GainLevel& L = pyr.level(0);
    const auto& F = s.img.features;
    int checked = 0;
    for (int r = 0; r < F.height(); r += 3)
      for (int c = 0; c < F.width(); c += 5) {
        const std::size_t p = static_cast<std::size_t>(r) * F.width() + c;
        const float* C = s.nm.vertex_features.row((r * 31 + c) % s.nm.NumVertices()).data();
        double o = 0;
        for (int k = 0; k < F.dim(); ++k) o += static_cast<double>(F.At(r, c)[k]) * C[k];
        // Covering p with C under the mask's or the silhouette's Z: the pixel enters Z. The
        // clamped DINeMo gain is NeMo's per-pixel Z with DINeMo's clutter: max(o − c, 0).
        const double change = image.PixelTerm(p, true, o, nullptr) - image.PixelTerm(p, false, 0.0, nullptr);
        const double expected = gc.clamp_unmasked && !gc.mask && gc.variant == LikelihoodVariant::kDinemo
                                    ? std::max(change, 0.0)
                                    : (gc.mask && !s.img.mask[p] ? 0.0 : change);
        CHECK(SampleGain(L, C, c + 0.5, r + 0.5, nullptr, nullptr) == Approx(expected).margin(1e-5));
        ++checked;
      }
    CHECK(checked > 100);
  }
}

TEST_CASE("grid ranking by GEMM + gathers equals the per-vertex score", "[likelihood][vertex_score]") {
  const GainScene s;
  for (const GainCase& gc : kGainCases) {
  CAPTURE(gc.name);
  const VertexGainPyramid pyr = Pyramid(Prepare(s, gc.variant, gc.mask), s, gc, 3);
  VertexGeometry geo;
  geo.Compute(s.nm.mesh);
  const auto grid = ViewpointGrid({});
  std::vector<ScoredViewpoint> best;
  GridScoreWorkspace G;
  for (int l = 0; l < pyr.NumLevels(); ++l) {
    ScoreViewpointsByVertices<Eigen::Dynamic>(pyr.level(l), geo, s.nm.vertex_features, grid, 5, G, best);
    REQUIRE(best.size() == 5);
    // The naive ranking.
    std::vector<std::pair<double, std::size_t>> ref;
    for (std::size_t h = 0; h < grid.size(); ++h)
      ref.push_back({-VertexScore<Eigen::Dynamic>(pyr.level(l), geo, s.nm.vertex_features, ViewpointToPose(grid[h])), h});
    std::stable_sort(ref.begin(), ref.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    for (std::size_t j = 0; j < best.size(); ++j) {
      CHECK(best[j].loss == Approx(ref[j].first).epsilon(1e-4));
      CHECK(best[j].viewpoint.azimuth == grid[ref[j].second].azimuth);
    }
    // The truth's neighbourhood wins: the best hypothesis is within one grid step of the truth.
    CHECK(std::abs(std::remainder(best[0].viewpoint.azimuth - s.truth.azimuth, 2 * std::numbers::pi)) < 31 * kDeg);
  }
  }
}

// The fast path scores hypotheses that differ only in theta by turning one projection; every
// score, not only the best few, must equal the per-vertex one, also for a grid in no order.
TEST_CASE("grid ranking scores every hypothesis of an unordered grid as the per-vertex score",
          "[likelihood][vertex_score]") {
  const GainScene s;
  VertexGeometry geo;
  geo.Compute(s.nm.mesh);
  // Thetas that are not the default's, two distances, the hypotheses shuffled.
  ViewpointGridOptions go;
  go.num_azimuths = 6;
  go.elevations_deg = {-20.0, 10.0, 45.0};
  go.thetas_deg = {-50.0, -10.0, 0.0, 25.0, 90.0};
  std::vector<Pascal3DViewpointd> grid = ViewpointGrid(go);
  go.distance = 4.2;
  for (const auto& vp : ViewpointGrid(go)) grid.push_back(vp);
  std::mt19937 rng(3);
  std::shuffle(grid.begin(), grid.end(), rng);
  for (const GainCase& gc : kGainCases) {
    CAPTURE(gc.name);
    const VertexGainPyramid pyr = Pyramid(Prepare(s, gc.variant, gc.mask), s, gc, 2);
    const GainLevel& L = pyr.level(1);
    std::vector<ScoredViewpoint> best;
    GridScoreWorkspace G;
    ScoreViewpointsByVertices<Eigen::Dynamic>(L, geo, s.nm.vertex_features, grid, grid.size(), G, best);
    REQUIRE(best.size() == grid.size());
    for (std::size_t j = 0; j < best.size(); ++j) {
      const double ref = -VertexScore<Eigen::Dynamic>(L, geo, s.nm.vertex_features, ViewpointToPose(best[j].viewpoint));
      CHECK(best[j].loss == Approx(ref).epsilon(1e-6).margin(1e-5));  // float GEMM vs float dots
      if (j > 0) CHECK(best[j - 1].loss <= best[j].loss);
    }
  }
}

// The blocked gathers on levels one pixel high or wide (both corners of that axis are one
// pixel) and on a window whose size is no multiple of anything, against the per-vertex score.
TEST_CASE("grid ranking equals the per-vertex score on levels one pixel wide or high", "[likelihood][vertex_score]") {
  const GainScene s;
  VertexGeometry geo;
  geo.Compute(s.nm.mesh);
  const auto grid = ViewpointGrid({});
  for (const GainCase& gc : kGainCases) {
    CAPTURE(gc.name);
    const VertexGainPyramid pyr = Pyramid(Prepare(s, gc.variant, gc.mask), s, gc, 2);
    const GainLevel& full = pyr.level(1);
    const GainLevel windows[] = {SubLevel(full, full.M.height(), 1, 0, full.M.width() / 2),
                                 SubLevel(full, 1, full.M.width(), full.M.height() / 2, 0),
                                 SubLevel(full, full.M.height() - 3, full.M.width() - 5, 1, 2)};
    for (const GainLevel& L : windows) {
      CAPTURE(L.M.height(), L.M.width());
      std::vector<ScoredViewpoint> best;
      GridScoreWorkspace G;
      ScoreViewpointsByVertices<Eigen::Dynamic>(L, geo, s.nm.vertex_features, grid, grid.size(), G, best);
      REQUIRE(best.size() == grid.size());
      int nonzero = 0;
      for (const auto& b : best) {
        const double ref = -VertexScore<Eigen::Dynamic>(L, geo, s.nm.vertex_features, ViewpointToPose(b.viewpoint));
        CHECK(b.loss == Approx(ref).epsilon(1e-6).margin(1e-5));
        nonzero += std::abs(ref) > 1e-3;
      }
      CHECK(nonzero > 10);
    }
  }
}

TEST_CASE("grid ranking with a vertex stride equals the per-vertex score of the subset", "[likelihood][vertex_score]") {
  const GainScene s;
  const LikelihoodImage image = Prepare(s, LikelihoodVariant::kDinemo, true);
  VertexGainPyramid pyr;
  pyr.Build(image, s.cam, 3);
  VertexGeometry geo;
  geo.Compute(s.nm.mesh);
  const auto grid = ViewpointGrid({});
  for (const int stride : {2, 3}) {
    CAPTURE(stride);
    // The subset, built explicitly: every stride-th vertex with stride times its area.
    const Eigen::Index n = (geo.size() + stride - 1) / stride;
    VertexGeometry sub;
    sub.X.resize(n, 3);
    sub.n.resize(n, 3);
    sub.area.resize(n);
    FeatureMatrix<float, Eigen::Dynamic> C(n, s.nm.vertex_features.cols());
    for (Eigen::Index j = 0; j < n; ++j) {
      sub.X.row(j) = geo.X.row(j * stride);
      sub.n.row(j) = geo.n.row(j * stride);
      sub.area(j) = stride * geo.area(j * stride);
      C.row(j) = s.nm.vertex_features.row(j * stride);
    }
    const GainLevel& top = pyr.level(pyr.NumLevels() - 1);
    std::vector<ScoredViewpoint> best;
    GridScoreWorkspace G;
    ScoreViewpointsByVertices<Eigen::Dynamic>(top, geo, s.nm.vertex_features, grid, 5, G, best, stride);
    REQUIRE(best.size() == 5);
    std::vector<std::pair<double, std::size_t>> ref;
    for (std::size_t h = 0; h < grid.size(); ++h)
      ref.push_back({-VertexScore<Eigen::Dynamic>(top, sub, C, ViewpointToPose(grid[h])), h});
    std::stable_sort(ref.begin(), ref.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    for (std::size_t j = 0; j < best.size(); ++j) {
      CHECK(best[j].loss == Approx(ref[j].first).epsilon(1e-4));
      CHECK(best[j].viewpoint.azimuth == grid[ref[j].second].azimuth);
    }
    CHECK(std::abs(std::remainder(best[0].viewpoint.azimuth - s.truth.azimuth, 2 * std::numbers::pi)) < 31 * kDeg);
  }
  std::vector<ScoredViewpoint> best;
  GridScoreWorkspace G;
  CHECK_THROWS_WITH(ScoreViewpointsByVertices<Eigen::Dynamic>(pyr.level(0), geo, s.nm.vertex_features, grid, 5, G, best, 0),
                    Catch::Contains("vertex_stride"));
}

TEST_CASE("projected-area weights count the rendered pixels", "[likelihood][vertex_score]") {
  const GainScene s;
  // A canvas large enough that the object is never cut by the border.
  const PinholeCamerad cam{375.0, 375.0, 100.0, 60.0, 200, 120};
  VertexGeometry geo;
  geo.Compute(s.nm.mesh);
  CHECK(geo.area.sum() == Approx(s.nm.mesh.FaceAreas().template cast<double>().sum()).epsilon(1e-9));
  for (const Pascal3DViewpointd vp : {Pascal3DViewpointd{0.3, 0.2, 0.0, 5.0}, Pascal3DViewpointd{2.0, 0.5, 0.2, 4.5},
                                      Pascal3DViewpointd{4.0, -0.1, -0.1, 5.5}}) {
    const Rigid3d T = ViewpointToPose(vp);
    test::NaiveRaster raster;
    test::NaiveRasterize(s.nm.mesh, T, cam, raster);
    const auto covered = static_cast<double>(std::count_if(raster.face_id.begin(), raster.face_id.end(),
                                                           [](std::int32_t f) { return f >= 0; }));
    double sum_w = 0;
    const Eigen::Matrix3d R = T.RotationMatrix();
    for (Eigen::Index i = 0; i < geo.size(); ++i) {
      const Eigen::Vector3d P = R * geo.X.row(i).transpose() + T.translation();
      sum_w += VertexWeight(geo.area(i), P, R * geo.n.row(i).transpose(), cam);
    }
    INFO("covered " << covered << " Σw " << sum_w);
    CHECK(sum_w == Approx(covered).epsilon(0.03));
  }
}
